//! dot_tracker/multi.rs (N dots): which blobs the re-acquisition may give to a lost dot. Images
//! are hand-drawn black 6 × 6 squares on white 200 (centroid: the square's centre, radius
//! R̂ = √(36/π) = 3.385 px), driven through the block's `Block` interface in the test kit.

use servoflow_camera::dot_tracker::{DotTracker, Params};
use servoflow_core::testkit::Harness;

const WHITE: u8 = 200;
const W: usize = 128;
const H: usize = 112;

/// A white canvas with black 6 × 6 squares at the given top-left pixels.
fn image(tops: &[(usize, usize)]) -> Vec<u8> {
    let mut img = vec![WHITE; W * H];
    for &(x0, y0) in tops {
        for y in y0..y0 + 6 {
            img[y * W + x0..y * W + x0 + 6].fill(0);
        }
    }
    img
}

/// The centred coordinates (px) of the square whose top-left pixel is (x0, y0).
fn centre(x0: usize, y0: usize) -> [f64; 2] {
    [
        x0 as f64 + 2.5 - 0.5 * W as f64,
        y0 as f64 + 2.5 - 0.5 * H as f64,
    ]
}

/// Feeds `img` as frame `k`; returns (feature, visible).
fn frame(h: &mut Harness, img: &[u8], k: u64) -> (Vec<f64>, Vec<f64>) {
    let im = h.inputs[0].as_image_mut().expect("an image input");
    im.data.copy_from_slice(img);
    im.frame = k;
    h.step();
    (
        h.outputs[0].as_vector().to_vec(),
        h.outputs[1].as_vector().to_vec(),
    )
}

/// A blob is claimed by a tracked dot (so not offered to a lost one) only within twice that dot's
/// coarse window, 2 (window_factor · R̂ + 2) = 2 (1.6 · 3.385 + 2) = 14.83 px. Dot 1, 20 px below
/// dot 0 (outside dot 0's windows), vanishes for a frame and comes back at the same place: it is
/// re-acquired there. A reach of 4 · window_factor · R̂ = 21.7 px would leave it to dot 0.
#[test]
fn a_blob_beyond_a_tracked_dots_claim_is_reacquired() {
    let (a, b) = ((40, 40), (40, 60));
    let initial = vec![centre(a.0, a.1).to_vec(), centre(b.0, b.1).to_vec()];
    let mut t = Harness::new(
        Box::new(
            DotTracker::new(Params {
                width: W as u64,
                height: H as u64,
                dots: 2,
                initial,
                ..Default::default()
            })
            .expect("valid params"),
        ),
        0.01,
        1,
    )
    .expect("allocates");
    let want = [centre(a.0, a.1), centre(b.0, b.1)].concat();
    let both = image(&[a, b]);
    let (f, vis) = frame(&mut t, &both, 1);
    assert_eq!(vis, [1.0, 1.0]);
    assert!(f.iter().zip(&want).all(|(x, y)| (x - y).abs() < 1e-9), "{f:?}");
    let (_, vis) = frame(&mut t, &image(&[a]), 2);
    assert_eq!(vis, [1.0, 0.0], "dot 1 gone");
    let (f, vis) = frame(&mut t, &both, 3);
    assert_eq!(vis, [1.0, 1.0], "dot 1 back");
    assert!(f.iter().zip(&want).all(|(x, y)| (x - y).abs() < 1e-9), "{f:?}");
}
