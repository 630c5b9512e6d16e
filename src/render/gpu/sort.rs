//! Deterministic device primitives (kernels in `sort.wgsl`): an exclusive
//! prefix sum of u32 words and a stable LSD radix sort of (key, value) u32
//! pairs, recorded into the caller's command encoder.
//!
//! Both are pure functions of their input: integer arithmetic only, no
//! atomics, and every invocation handles a fixed contiguous run, so the
//! result does not depend on how the device schedules work — the renderer
//! needs bit-identical repeats.
//!
//! Sort: 4 bits per pass, passes beyond `bits` skipped. A pass is a
//! per-block digit histogram `hist[digit * nblocks + block]`, its exclusive
//! scan (with [`Sorter::scan`]'s kernels), and a scatter where each block
//! recomputes its per-run digit counts, scans them across its runs and
//! writes every key to its digit's global start + the equal digits before
//! it in the block; so equal keys keep their input order (stable).
//! Scan: blocks of 8192 words reduced to block sums, those scanned the same
//! way (recursively), then each block scanned with its offset.

use crate::Result;
use wgpu::util::DeviceExt;

const SOURCE: &str = include_str!("sort.wgsl");

/// Elements per workgroup (256 invocations × 32), as in `sort.wgsl`.
const BLOCK: u32 = 8192;
/// Digit bits per sort pass, and digits.
const RADIX_BITS: u32 = 4;
const DIGITS: u32 = 1 << RADIX_BITS;
/// Bytes of one `Params` record in `sort.wgsl`.
const PARAMS_BYTES: u64 = 32;

#[derive(Clone, Copy)]
enum Kernel {
    Reduce,
    Down,
    Hist,
    Scatter,
}

/// One dispatch of a plan: its kernel, parameters, buffers (binding,
/// buffer, bound bytes) and workgroup count.
struct Step {
    kernel: Kernel,
    params: [u32; 8],
    bufs: Vec<(u32, wgpu::Buffer, u64)>,
    blocks: u32,
}

/// Deterministic device primitives: an exclusive u32 scan and a stable
/// LSD radix sort of (key, value) pairs. Integer-only, atomic-free, with a
/// fixed work split, so every run gives the same bits whatever the device's
/// scheduling. Holds the pipelines and its temp buffers (grown on demand,
/// reused from call to call).
pub(crate) struct Sorter {
    scan_layout: wgpu::BindGroupLayout,
    sort_layout: wgpu::BindGroupLayout,
    reduce: wgpu::ComputePipeline,
    down: wgpu::ComputePipeline,
    hist: wgpu::ComputePipeline,
    scatter: wgpu::ComputePipeline,
    /// Block sums of the scan levels above the array (level 1, 2, …).
    levels: Vec<Option<wgpu::Buffer>>,
    /// Bound where a kernel's binding is unused (the top scan level has no
    /// upper level).
    dummy: wgpu::Buffer,
    /// Ping-pong keys and values of the sort, and its histogram.
    tmp_keys: Option<wgpu::Buffer>,
    tmp_vals: Option<wgpu::Buffer>,
    hist_buf: Option<wgpu::Buffer>,
    /// Workgroups per grid row (the device's per-dimension limit; lowered
    /// by a test to exercise the 2D grid).
    max_groups_x: u32,
}

/// `buf` grown to at least `bytes` (power of two, at most `max`), or an
/// error when `bytes` exceeds the device's binding limit.
fn ensure(
    device: &wgpu::Device,
    buf: &mut Option<wgpu::Buffer>,
    bytes: u64,
    what: &str,
) -> Result<wgpu::Buffer> {
    let max = max_binding(device);
    let bytes = bytes.max(16);
    if bytes > max {
        return Err(super::device_error(format!(
            "the sort's {what} buffer of {bytes} bytes exceeds the device's \
             storage binding limit of {max} bytes"
        )));
    }
    if let Some(b) = buf.as_ref().filter(|b| b.size() >= bytes) {
        return Ok(b.clone());
    }
    let b = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some(what),
        size: bytes.next_power_of_two().min(max),
        usage: wgpu::BufferUsages::STORAGE
            | wgpu::BufferUsages::COPY_SRC
            | wgpu::BufferUsages::COPY_DST,
        mapped_at_creation: false,
    });
    *buf = Some(b.clone());
    Ok(b)
}

fn max_binding(device: &wgpu::Device) -> u64 {
    let l = device.limits();
    l.max_storage_buffer_binding_size.min(l.max_buffer_size)
}

/// Checks that the caller's `buf` holds `words` u32 words and can be bound.
fn check_caller(device: &wgpu::Device, buf: &wgpu::Buffer, words: u64, what: &str) -> Result<()> {
    let bytes = 4 * words;
    if buf.size() < bytes {
        return Err(super::device_error(format!(
            "{what} buffer of {} bytes is too small for {words} u32 words",
            buf.size()
        )));
    }
    let max = max_binding(device);
    if bytes > max {
        return Err(super::device_error(format!(
            "{what}: {bytes} bytes exceed the device's storage binding limit of {max} bytes"
        )));
    }
    Ok(())
}

impl Sorter {
    /// Compiles the kernels.
    pub fn new(device: &wgpu::Device) -> Sorter {
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("sort.wgsl"),
            source: wgpu::ShaderSource::Wgsl(SOURCE.into()),
        });
        let entry = |binding: u32, uniform: bool| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: if uniform {
                    wgpu::BufferBindingType::Uniform
                } else {
                    wgpu::BufferBindingType::Storage { read_only: false }
                },
                // The parameters of all dispatches of a call share one
                // buffer, one record per dispatch.
                has_dynamic_offset: uniform,
                min_binding_size: None,
            },
            count: None,
        };
        let layout = |bindings: &[u32]| {
            let entries: Vec<_> = bindings.iter().map(|&b| entry(b, b == 0)).collect();
            device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                label: Some("sort"),
                entries: &entries,
            })
        };
        let scan_layout = layout(&[0, 1, 2]);
        let sort_layout = layout(&[0, 3, 4, 5, 6, 7]);
        let pipeline = |bgl: &wgpu::BindGroupLayout, entry: &str| {
            let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some(entry),
                bind_group_layouts: &[Some(bgl)],
                immediate_size: 0,
            });
            device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                label: Some(entry),
                layout: Some(&pl),
                module: &module,
                entry_point: Some(entry),
                compilation_options: Default::default(),
                cache: None,
            })
        };
        let reduce = pipeline(&scan_layout, "scan_reduce");
        let down = pipeline(&scan_layout, "scan_down");
        let hist = pipeline(&sort_layout, "sort_hist");
        let scatter = pipeline(&sort_layout, "sort_scatter");
        let dummy = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("sort dummy"),
            size: 16,
            usage: wgpu::BufferUsages::STORAGE,
            mapped_at_creation: false,
        });
        Sorter {
            scan_layout,
            sort_layout,
            reduce,
            down,
            hist,
            scatter,
            levels: Vec::new(),
            dummy,
            tmp_keys: None,
            tmp_vals: None,
            hist_buf: None,
            max_groups_x: device.limits().max_compute_workgroups_per_dimension.max(1),
        }
    }

    /// Records into `enc` an in-place exclusive prefix sum of the `n` u32
    /// words buf[0..n], and writes their total to buf[n] (so `buf` must
    /// hold n + 1 words). n may be 0 (then buf[0] = 0). Wrapping u32
    /// arithmetic.
    pub fn scan(
        &mut self,
        device: &wgpu::Device,
        enc: &mut wgpu::CommandEncoder,
        buf: &wgpu::Buffer,
        n: u32,
    ) -> Result<()> {
        check_caller(device, buf, u64::from(n) + 1, "scan")?;
        let mut steps = Vec::new();
        self.plan_scan(device, &mut steps, buf, n)?;
        self.record(device, enc, &steps);
        Ok(())
    }

    /// Records into `enc` a stable sort of the n pairs (keys[i], values[i])
    /// by the low `bits` bits of the key (1 <= bits <= 32; higher key bits
    /// are ignored for the order but keys keep all their bits). Result left
    /// in `keys`/`values` themselves. n may be 0 or 1.
    pub fn sort_pairs(
        &mut self,
        device: &wgpu::Device,
        enc: &mut wgpu::CommandEncoder,
        keys: &wgpu::Buffer,
        values: &wgpu::Buffer,
        n: u32,
        bits: u32,
    ) -> Result<()> {
        if !(1..=32).contains(&bits) {
            return Err(super::device_error(format!(
                "sort_pairs: bits = {bits}, must be in 1..=32"
            )));
        }
        check_caller(device, keys, n.into(), "sort keys")?;
        check_caller(device, values, n.into(), "sort values")?;
        if n <= 1 {
            return Ok(());
        }
        let bytes = 4 * u64::from(n);
        let nblocks = n.div_ceil(BLOCK);
        let hist_words = u64::from(nblocks) * u64::from(DIGITS);
        let hist_n = u32::try_from(hist_words)
            .map_err(|_| super::device_error(format!("sort of {n} pairs: histogram too large")))?;
        let tk = ensure(device, &mut self.tmp_keys, bytes, "sort keys")?;
        let tv = ensure(device, &mut self.tmp_vals, bytes, "sort values")?;
        let hist = ensure(
            device,
            &mut self.hist_buf,
            4 * (hist_words + 1),
            "histogram",
        )?;
        let hist_bytes = 4 * hist_words;
        let passes = bits.div_ceil(RADIX_BITS);
        let mut src = (keys.clone(), values.clone());
        let mut dst = (tk, tv);
        let mut steps = Vec::new();
        for pass in 0..passes {
            let shift = pass * RADIX_BITS;
            let width = RADIX_BITS.min(bits - shift);
            let params = [n, nblocks, shift, (1 << width) - 1, 0, 0, 0, 0];
            let bufs = vec![
                (3, src.0.clone(), bytes),
                (4, src.1.clone(), bytes),
                (5, hist.clone(), hist_bytes),
                (6, dst.0.clone(), bytes),
                (7, dst.1.clone(), bytes),
            ];
            steps.push(Step {
                kernel: Kernel::Hist,
                params,
                bufs: bufs.clone(),
                blocks: nblocks,
            });
            self.plan_scan(device, &mut steps, &hist, hist_n)?;
            steps.push(Step {
                kernel: Kernel::Scatter,
                params,
                bufs,
                blocks: nblocks,
            });
            std::mem::swap(&mut src, &mut dst);
        }
        self.record(device, enc, &steps);
        if passes % 2 == 1 {
            // The result is in the temp buffers (`src` after the swap).
            enc.copy_buffer_to_buffer(&src.0, 0, keys, 0, bytes);
            enc.copy_buffer_to_buffer(&src.1, 0, values, 0, bytes);
        }
        Ok(())
    }

    /// Appends the dispatches of an in-place exclusive scan of data[0..n]
    /// (total to data[n]): reduce level by level to block sums until one
    /// block is left, scan that, then scan every level down with its
    /// block offsets.
    fn plan_scan(
        &mut self,
        device: &wgpu::Device,
        steps: &mut Vec<Step>,
        data: &wgpu::Buffer,
        n: u32,
    ) -> Result<()> {
        let mut sizes = vec![n];
        while let Some(&last) = sizes.last().filter(|&&s| s > BLOCK) {
            sizes.push(last.div_ceil(BLOCK));
        }
        let mut arrays = vec![data.clone()];
        for (l, &s) in sizes.iter().enumerate().skip(1) {
            if self.levels.len() < l {
                self.levels.push(None);
            }
            let words = u64::from(s) + 1;
            arrays.push(ensure(
                device,
                &mut self.levels[l - 1],
                4 * words,
                "scan level",
            )?);
        }
        let bytes = |l: usize| 4 * (u64::from(sizes[l]) + 1);
        let top = sizes.len() - 1;
        for l in 0..top {
            steps.push(Step {
                kernel: Kernel::Reduce,
                params: [sizes[l], sizes[l + 1], 0, 0, 0, 0, 0, 0],
                bufs: vec![
                    (1, arrays[l].clone(), bytes(l)),
                    (2, arrays[l + 1].clone(), bytes(l + 1)),
                ],
                blocks: sizes[l + 1],
            });
        }
        steps.push(Step {
            kernel: Kernel::Down,
            params: [sizes[top], 1, 0, 0, 0, 0, 0, 0],
            bufs: vec![
                (1, arrays[top].clone(), bytes(top)),
                (2, self.dummy.clone(), 16),
            ],
            blocks: 1,
        });
        for l in (0..top).rev() {
            steps.push(Step {
                kernel: Kernel::Down,
                params: [sizes[l], sizes[l + 1], 0, 0, 1, 0, 0, 0],
                bufs: vec![
                    (1, arrays[l].clone(), bytes(l)),
                    (2, arrays[l + 1].clone(), bytes(l + 1)),
                ],
                blocks: sizes[l + 1],
            });
        }
        Ok(())
    }

    /// Records `steps` as one compute pass. Each dispatch has its own
    /// parameter record in one fresh uniform buffer (a buffer written with
    /// `queue.write_buffer` would hold only its last value by the time the
    /// encoder runs).
    fn record(&self, device: &wgpu::Device, enc: &mut wgpu::CommandEncoder, steps: &[Step]) {
        let limits = device.limits();
        let stride = PARAMS_BYTES.max(u64::from(limits.min_uniform_buffer_offset_alignment));
        let mut bytes = vec![0u8; stride as usize * steps.len()];
        for (k, s) in steps.iter().enumerate() {
            let at = k * stride as usize;
            bytes[at..at + PARAMS_BYTES as usize].copy_from_slice(bytemuck::cast_slice(&s.params));
        }
        let params = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("sort params"),
            contents: &bytes,
            usage: wgpu::BufferUsages::UNIFORM,
        });
        let groups: Vec<_> =
            steps
                .iter()
                .map(|s| {
                    let layout = match s.kernel {
                        Kernel::Reduce | Kernel::Down => &self.scan_layout,
                        Kernel::Hist | Kernel::Scatter => &self.sort_layout,
                    };
                    let mut entries = vec![wgpu::BindGroupEntry {
                        binding: 0,
                        resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                            buffer: &params,
                            offset: 0,
                            size: wgpu::BufferSize::new(PARAMS_BYTES),
                        }),
                    }];
                    entries.extend(s.bufs.iter().map(|(binding, buf, size)| {
                        wgpu::BindGroupEntry {
                            binding: *binding,
                            resource: wgpu::BindingResource::Buffer(wgpu::BufferBinding {
                                buffer: buf,
                                offset: 0,
                                size: wgpu::BufferSize::new(*size),
                            }),
                        }
                    }));
                    device.create_bind_group(&wgpu::BindGroupDescriptor {
                        label: Some("sort"),
                        layout,
                        entries: &entries,
                    })
                })
                .collect();
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("sort"),
            timestamp_writes: None,
        });
        for (k, (s, bg)) in steps.iter().zip(&groups).enumerate() {
            pass.set_pipeline(match s.kernel {
                Kernel::Reduce => &self.reduce,
                Kernel::Down => &self.down,
                Kernel::Hist => &self.hist,
                Kernel::Scatter => &self.scatter,
            });
            pass.set_bind_group(0, bg, &[(k as u64 * stride) as u32]);
            // 2D grid: one dimension holds at most max_groups_x
            // workgroups; the kernels skip the padding of the last row.
            let x = s.blocks.clamp(1, self.max_groups_x);
            pass.dispatch_workgroups(x, s.blocks.max(1).div_ceil(x), 1);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Words past the end of every test buffer, which must stay untouched.
    const SLACK: usize = 3;
    const SENTINEL: u32 = 0xdead_beef;

    /// The device `Gpu::new` opens. No silent skip: without an adapter
    /// the test fails.
    fn open() -> (wgpu::Device, wgpu::Queue) {
        match super::super::open_device() {
            Ok((device, queue, _, _)) => (device, queue),
            Err(e) => panic!("the wgpu tests need an adapter (Mesa lavapipe): {e}"),
        }
    }

    /// A caller-style buffer holding `data` and then SLACK sentinels.
    fn upload(device: &wgpu::Device, data: &[u32]) -> wgpu::Buffer {
        let mut v = data.to_vec();
        v.extend([SENTINEL; SLACK]);
        device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("test data"),
            contents: bytemuck::cast_slice(&v),
            usage: wgpu::BufferUsages::STORAGE
                | wgpu::BufferUsages::COPY_SRC
                | wgpu::BufferUsages::COPY_DST,
        })
    }

    /// Submits `enc`, then reads every buffer of `bufs` back whole.
    fn finish_and_read(
        device: &wgpu::Device,
        queue: &wgpu::Queue,
        mut enc: wgpu::CommandEncoder,
        bufs: &[&wgpu::Buffer],
    ) -> Vec<Vec<u32>> {
        let rbs: Vec<_> = bufs
            .iter()
            .map(|b| {
                let rb = device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("readback"),
                    size: b.size(),
                    usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                });
                enc.copy_buffer_to_buffer(b, 0, &rb, 0, b.size());
                rb
            })
            .collect();
        queue.submit([enc.finish()]);
        for rb in &rbs {
            rb.map_async(wgpu::MapMode::Read, .., |r| r.expect("map"));
        }
        device
            .poll(wgpu::PollType::wait_indefinitely())
            .expect("poll");
        rbs.iter()
            .map(|rb| bytemuck::pod_collect_to_vec(&rb.get_mapped_range(..)))
            .collect()
    }

    fn cpu_scan(data: &[u32]) -> Vec<u32> {
        let mut acc = 0u32;
        let mut out: Vec<u32> = data
            .iter()
            .map(|&v| {
                let r = acc;
                acc = acc.wrapping_add(v);
                r
            })
            .collect();
        out.push(acc);
        out
    }

    #[test]
    fn scan_matches_cpu() {
        let (device, queue) = open();
        let mut sorter = Sorter::new(&device);
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let sizes = [
            0, 1, 255, 256, 257, 1025, 8191, 8192, 8193, 100_003, 3_000_000,
        ];
        let inputs: Vec<Vec<u32>> = sizes
            .iter()
            .map(|&n| {
                // Sizes spread over all magnitudes: large ones wrap.
                (0..n)
                    .map(|_| rng.random::<u32>() >> rng.random_range(0..32))
                    .collect()
            })
            .collect();
        // All scans in one encoder: per-dispatch parameters and shared
        // temp buffers must not interfere.
        let mut bufs: Vec<_> = inputs
            .iter()
            .map(|v| {
                let mut v = v.clone();
                v.push(SENTINEL); // the total's slot
                upload(&device, &v)
            })
            .collect();
        let mut enc = device.create_command_encoder(&Default::default());
        for (b, &n) in bufs.iter().zip(&sizes) {
            sorter.scan(&device, &mut enc, b, n).unwrap();
        }
        let refs: Vec<_> = bufs.iter().collect();
        let got = finish_and_read(&device, &queue, enc, &refs);
        for ((g, v), &n) in got.iter().zip(&inputs).zip(&sizes) {
            let want = cpu_scan(v);
            let n = n as usize;
            assert_eq!(g.len(), n + 1 + SLACK);
            if let Some(i) = (0..=n).find(|&i| g[i] != want[i]) {
                panic!("scan of {n}: word {i} is {}, want {}", g[i], want[i]);
            }
            assert!(
                g[n + 1..].iter().all(|&w| w == SENTINEL),
                "scan of {n} wrote past n"
            );
        }
        bufs.clear();
    }

    /// Keys drawn from a pool of n / 8 values (many duplicates at every
    /// width), with random bits above `bits` that the order must ignore.
    fn random_keys(rng: &mut ChaCha8Rng, n: usize, bits: u32) -> Vec<u32> {
        let low = if bits == 32 {
            u32::MAX
        } else {
            (1u32 << bits) - 1
        };
        let pool: Vec<u32> = (0..n / 8 + 1).map(|_| rng.random()).collect();
        (0..n)
            .map(|_| pool[rng.random_range(0..pool.len())] & low | rng.random::<u32>() & !low)
            .collect()
    }

    fn cpu_sort(keys: &[u32], bits: u32) -> (Vec<u32>, Vec<u32>) {
        let low = if bits == 32 {
            u32::MAX
        } else {
            (1u32 << bits) - 1
        };
        let mut pairs: Vec<(u32, u32)> = keys.iter().copied().zip(0..).collect();
        pairs.sort_by_key(|p| p.0 & low);
        pairs.into_iter().unzip()
    }

    #[test]
    fn sort_pairs_matches_stable_cpu_sort() {
        let (device, queue) = open();
        let mut sorter = Sorter::new(&device);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for n in [0usize, 1, 2, 1000, 65_537, 1_000_003] {
            // Every width for this n in one encoder.
            let widths = [1, 4, 5, 12, 31, 32];
            let inputs: Vec<_> = widths
                .iter()
                .map(|&b| random_keys(&mut rng, n, b))
                .collect();
            let index: Vec<u32> = (0..n as u32).collect();
            let bufs: Vec<_> = inputs
                .iter()
                .map(|k| (upload(&device, k), upload(&device, &index)))
                .collect();
            let mut enc = device.create_command_encoder(&Default::default());
            for ((k, v), &bits) in bufs.iter().zip(&widths) {
                sorter
                    .sort_pairs(&device, &mut enc, k, v, n as u32, bits)
                    .unwrap();
            }
            let refs: Vec<_> = bufs.iter().flat_map(|(k, v)| [k, v]).collect();
            let got = finish_and_read(&device, &queue, enc, &refs);
            for ((keys, &bits), g) in inputs.iter().zip(&widths).zip(got.chunks(2)) {
                let (wk, wv) = cpu_sort(keys, bits);
                for (what, g, w) in [("keys", &g[0], &wk), ("values", &g[1], &wv)] {
                    if let Some(i) = (0..n).find(|&i| g[i] != w[i]) {
                        panic!(
                            "sort of {n} by {bits} bits: {what}[{i}] = {}, want {}",
                            g[i], w[i]
                        );
                    }
                    assert!(g[n..].iter().all(|&w| w == SENTINEL), "sort wrote past n");
                }
            }
        }
    }

    #[test]
    fn sort_pairs_repeats_bit_identical() {
        let (device, queue) = open();
        let mut sorter = Sorter::new(&device);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let n = 300_001;
        let keys = random_keys(&mut rng, n, 32);
        let vals: Vec<u32> = (0..n).map(|_| rng.random()).collect();
        let mut runs = Vec::new();
        for _ in 0..2 {
            let (k, v) = (upload(&device, &keys), upload(&device, &vals));
            let mut enc = device.create_command_encoder(&Default::default());
            sorter
                .sort_pairs(&device, &mut enc, &k, &v, n as u32, 32)
                .unwrap();
            runs.push(finish_and_read(&device, &queue, enc, &[&k, &v]));
        }
        assert!(runs[0] == runs[1], "two runs on the same input differ");
        let (wk, _) = cpu_sort(&keys, 32);
        assert!(runs[0][0][..n] == wk[..], "keys not sorted");
    }

    /// Grids of several rows with padding workgroups (normally only past
    /// 65535 blocks): 3 workgroups per row.
    #[test]
    fn two_dimensional_grids() {
        let (device, queue) = open();
        let mut sorter = Sorter::new(&device);
        sorter.max_groups_x = 3;
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = 10 * BLOCK as usize + 5;
        let data: Vec<u32> = (0..n).map(|_| rng.random()).collect();
        let mut with_total = data.clone();
        with_total.push(0);
        let s = upload(&device, &with_total);
        let keys = random_keys(&mut rng, n, 9);
        let index: Vec<u32> = (0..n as u32).collect();
        let (k, v) = (upload(&device, &keys), upload(&device, &index));
        let mut enc = device.create_command_encoder(&Default::default());
        sorter.scan(&device, &mut enc, &s, n as u32).unwrap();
        sorter
            .sort_pairs(&device, &mut enc, &k, &v, n as u32, 9)
            .unwrap();
        let got = finish_and_read(&device, &queue, enc, &[&s, &k, &v]);
        assert!(got[0][..=n] == cpu_scan(&data)[..], "scan on a 2D grid");
        let (wk, wv) = cpu_sort(&keys, 9);
        assert!(
            got[1][..n] == wk[..] && got[2][..n] == wv[..],
            "sort on a 2D grid"
        );
    }

    #[test]
    fn bad_arguments_are_errors() {
        let (device, _queue) = open();
        let mut sorter = Sorter::new(&device);
        let b = upload(&device, &[1, 2, 3, 4]);
        let mut enc = device.create_command_encoder(&Default::default());
        for bits in [0, 33] {
            assert!(
                sorter
                    .sort_pairs(&device, &mut enc, &b, &b, 2, bits)
                    .is_err()
            );
        }
        // 4 + SLACK = 7 words: 8 pairs and a scan of 7 (8 words) do not fit.
        assert!(sorter.sort_pairs(&device, &mut enc, &b, &b, 8, 4).is_err());
        assert!(sorter.scan(&device, &mut enc, &b, 7).is_err());
        assert!(sorter.scan(&device, &mut enc, &b, 6).is_ok());
    }
}
