# Reference values for tests/eval/image.rs::matches_scikit_image_and_scipy_references.
# Run with numpy, scipy and scikit-image installed: python3 eval_ssim_reference.py
import numpy as np
from skimage.metrics import structural_similarity
from scipy.ndimage import correlate1d
W,H=200,180
x=np.arange(W)[None,:,None]; y=np.arange(H)[:,None,None]; c=np.arange(3)[None,None,:]
ka=(x*x + 3*y + 7*c) % 251
kb=(x*x + 3*y + 7*c + (x*y*c + x) % 5) % 251
a=(ka.astype(np.float32)/np.float32(255)).astype(np.float64)
b=(kb.astype(np.float32)/np.float32(255)).astype(np.float64)
print("skimage", repr(structural_similarity(a,b,gaussian_weights=True,sigma=1.5,use_sample_covariance=False,data_range=1.0,channel_axis=2)))
g=np.exp(-(np.arange(11)-5.0)**2/4.5); g/=g.sum()
C1,C2=1e-4,9e-4
def filt(p,mode):
    if mode=='same':
        q=correlate1d(p,g,axis=1,mode='constant',cval=0.0)
        return correlate1d(q,g,axis=0,mode='constant',cval=0.0)
    q=correlate1d(p,g,axis=1,mode='constant')[:,5:-5]
    return correlate1d(q,g,axis=0,mode='constant')[5:-5,:]
def maps(p,q,mode):
    m1,m2=filt(p,mode),filt(q,mode)
    s11=filt(p*p,mode)-m1*m1; s22=filt(q*q,mode)-m2*m2; s12=filt(p*q,mode)-m1*m2
    cs=(2*s12+C2)/(s11+s22+C2); l=(2*m1*m2+C1)/(m1*m1+m2*m2+C1)
    return (l*cs).mean(), cs.mean()
print("same", repr(np.mean([maps(a[:,:,k],b[:,:,k],'same')[0] for k in range(3)])))
wts=[0.0448,0.2856,0.3001,0.2363,0.1333]
def pool(p):
    h,w=p.shape; h,w=h//2*2,w//2*2; p=p[:h,:w]
    return 0.25*(p[0::2,0::2]+p[1::2,0::2]+p[0::2,1::2]+p[1::2,1::2])
vals=[]
for k in range(3):
    p,q=a[:,:,k],b[:,:,k]; v=1.0
    for i,wt in enumerate(wts):
        s,cs=maps(p,q,'valid')
        if i<4: v*=max(cs,0)**wt; p,q=pool(p),pool(q)
        else: v*=max(s,0)**wt
    vals.append(v)
print("ms", repr(np.mean(vals)))
