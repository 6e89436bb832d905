//! software_camera/mod.rs: the image-buffer budget and the checks of the dots' white discs on the
//! card, at the numbers the block's docs give.

use servoflow_camera::software_camera::{image_buffer_bytes, Params, SoftwareCamera};
use servoflow_core::limits::MAX_BLOCK_BUFFER_BYTES;
use servoflow_core::testkit::Harness;

/// W·H bytes of output image, 4 W·H of f32 scratch and, with a latency L > 0, (L + 1) W·H of
/// ring frames; the block reports all but the output image (a signal, counted by the model).
#[test]
fn image_buffers_are_counted_per_frame_of_latency() {
    assert_eq!(image_buffer_bytes(640, 480, 0), 5 * 640 * 480);
    assert_eq!(image_buffer_bytes(640, 480, 3), (5 + 4) * 640 * 480);
    assert_eq!(image_buffer_bytes(100, 20, 1), (5 + 2) * 100 * 20);
    for (latency, frames) in [(0u64, 0u64), (2, 3)] {
        let cam = SoftwareCamera::new(Params {
            width: 64,
            height: 32,
            latency,
            ..Default::default()
        })
        .unwrap();
        let h = Harness::new(Box::new(cam), 0.01, 1).unwrap();
        assert_eq!(
            h.block.buffer_bytes(),
            (4 + frames) * 64 * 32,
            "latency {latency}"
        );
    }
    // A latency whose buffers pass the limit is refused at `latency`; one frame less is not.
    let (w, hgt) = (4096u64, 4096u64);
    let most = MAX_BLOCK_BUFFER_BYTES / (w * hgt) - 6;
    let p = |latency: u64| Params {
        width: w,
        height: hgt,
        latency,
        ..Default::default()
    };
    assert!(image_buffer_bytes(w, hgt, most) <= MAX_BLOCK_BUFFER_BYTES);
    assert!(image_buffer_bytes(w, hgt, most + 1) > MAX_BLOCK_BUFFER_BYTES);
    let e = SoftwareCamera::new(p(most + 1)).err().expect("refused");
    assert_eq!(e.param.as_deref(), Some("latency"), "{}", e.message);
    assert!(
        e.message.contains(&format!("at most {most}")),
        "{}",
        e.message
    );
}

/// Each dot's white disc must lie on the card: |x| + ring_radius ≤ card_size/2 and the same for
/// |y| (card 0.12 m, ring 0.016 m: up to 0.044 m from the centre on either axis).
#[test]
fn a_dots_white_disc_must_lie_on_the_card() {
    let at = |x: f64, y: f64| {
        SoftwareCamera::new(Params {
            points: vec![vec![x, y, 0.0]],
            ..Default::default()
        })
    };
    for (x, y) in [(0.044, 0.0), (0.0, 0.044), (-0.044, -0.044)] {
        assert!(at(x, y).is_ok(), "({x}, {y}) fits");
    }
    for (x, y) in [(0.045, 0.0), (0.0, 0.045), (0.0, -0.05), (-0.05, 0.0)] {
        let e = at(x, y).err().expect("refused");
        assert_eq!(e.param.as_deref(), Some("points"));
        assert!(e.message.contains("white disc"), "{}", e.message);
    }
}
