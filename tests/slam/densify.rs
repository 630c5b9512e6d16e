//! Densification adds Gaussians exactly where docs/CONVENTIONS.md §4's rule says, on a
//! constructed case: a wall at 2 m mapped on its left three quarters, observed
//! with a near object (1 m), a far patch (3 m) and a hole (no depth).

use vcs_slam::geom::{Intrinsics, Pose};
use vcs_slam::img::Image;
use vcs_slam::map::gaussians::SeedOptions;
use vcs_slam::map::{GaussianMap, ScaleKind};
use vcs_slam::render::{RenderRequest, render};
use vcs_slam::slam::config::DensifyConfig;
use vcs_slam::slam::densify::{densify_mask, new_content_fraction};

const W: usize = 48;
const H: usize = 36;
/// Columns `0..MAPPED` are in the map (most of the image, so the median
/// depth error is that of mapped pixels).
const MAPPED: usize = 36;

fn inside(x: usize, y: usize, r: (usize, usize, usize, usize)) -> bool {
    (r.0..r.1).contains(&x) && (r.2..r.3).contains(&y)
}

#[test]
fn adds_exactly_where_the_rule_says() {
    let intr = Intrinsics::new(40.0, 40.0, 23.5, 17.5, W, H).unwrap();
    let color = Image::filled(W, H, 3, 0.5);
    let wall = Image::filled(W, H, 1, 2.0);
    let left: Vec<bool> = (0..W * H).map(|p| p % W < MAPPED).collect();
    let mut map = GaussianMap::new(ScaleKind::Isotropic, 0);
    // Nearly opaque, so the mapped half renders S ≈ 1 and D ≈ 2 m.
    let opts = SeedOptions {
        opacity_logit: 6.0,
        ..Default::default()
    };
    map.seed_from_rgbd(
        &color,
        &wall,
        None,
        &intr,
        &Pose::IDENTITY,
        Some(&left),
        1,
        &opts,
    )
    .unwrap();
    let near = (4, 10, 4, 10);
    let far = (12, 18, 20, 26);
    let hole = (4, 8, 28, 32);
    let hole_right = (40, 44, 4, 8);
    let mut obs = wall.clone();
    for y in 0..H {
        for x in 0..W {
            let v = if inside(x, y, near) {
                1.0
            } else if inside(x, y, far) {
                3.0
            } else if inside(x, y, hole) || inside(x, y, hole_right) {
                0.0
            } else {
                2.0
            };
            obs.set(0, x, y, v);
        }
    }
    let req = RenderRequest {
        depth: true,
        silhouette: true,
        ..Default::default()
    };
    let (out, _) = render(&map, &intr, &Pose::IDENTITY, &req).unwrap();
    let (d, s) = (out.depth.unwrap(), out.silhouette.unwrap());
    let mask = densify_mask(&s, &d, &obs, 0.5, 50.0);
    for y in 0..H {
        for x in 0..W {
            let m = mask[y * W + x];
            let why = format!(
                "pixel ({x}, {y}): S {} D {} obs {}",
                s.get(0, x, y),
                d.get(0, x, y),
                obs.get(0, x, y)
            );
            if inside(x, y, hole) || inside(x, y, hole_right) {
                assert!(!m, "no sensor depth, never added: {why}");
            } else if x >= MAPPED + 3 {
                assert!(m, "unmapped half (S < 0.5) is added: {why}");
            } else if x < MAPPED - 3 && inside(x, y, near) {
                assert!(
                    m,
                    "new surface in front (D > D_obs, large error) is added: {why}"
                );
            } else if x < MAPPED - 3 {
                // Mapped, consistent or behind the map (far patch: D < D_obs): kept as is.
                assert!(!m, "mapped pixel is not added: {why}");
            } else {
                // The border band: the silhouette decides.
                assert_eq!(m, s.get(0, x, y) < 0.5, "{why}");
            }
        }
    }
    // Seeding through the mask adds one Gaussian per selected pixel, at its
    // back-projection, stamped with the frame index.
    let before = map.len();
    let opts = SeedOptions {
        frame_index: 8,
        ..Default::default()
    };
    let added = map
        .seed_from_rgbd(
            &color,
            &obs,
            None,
            &intr,
            &Pose::IDENTITY,
            Some(&mask),
            1,
            &opts,
        )
        .unwrap();
    assert_eq!(added, mask.iter().filter(|&&m| m).count());
    assert_eq!(map.len(), before + added);
    // The mapping trigger's measure is the same rule's share of the frame
    // (here the unmapped quarter, the near object and the border band).
    let share = new_content_fraction(&s, &d, &obs, &DensifyConfig::default());
    assert_eq!(share, added as f64 / (W * H) as f64);
    assert!(share > 0.15 && share < 0.3, "{share}");
    let first = (0..W * H).find(|&p| mask[p]).unwrap();
    let (x, y) = ((first % W) as f32, (first / W) as f32);
    let z = obs.data[first];
    let want = intr.backproject(x, y, z);
    assert_eq!(map.mean(before), want.to_array());
    assert!(map.added_at[before..].iter().all(|&t| t == 8));
}
