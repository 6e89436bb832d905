//! software_camera/mod.rs: the image-buffer budget and the checks of the dots' white discs on the
//! card, at the numbers the block's docs give.

use servoflow_camera::software_camera::{image_buffer_bytes, Params, SoftwareCamera};
use servoflow_core::limits::MAX_BLOCK_BUFFER_BYTES;
use servoflow_core::testkit::Harness;

/// A camera of `p` at the origin, the card at `target` (m, no rotation), after `ticks` ticks of
/// `dt` seconds.
fn shoot(p: Params, dt: f64, target: [f64; 3], ticks: usize) -> Harness {
    let cam = SoftwareCamera::new(p).unwrap();
    let mut h = Harness::new(Box::new(cam), dt, 3).unwrap();
    h.inputs[0]
        .as_vector_mut()
        .copy_from_slice(&[0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]);
    let [x, y, z] = target;
    h.inputs[1]
        .as_vector_mut()
        .copy_from_slice(&[x, y, z, 1.0, 0.0, 0.0, 0.0]);
    for _ in 0..ticks {
        h.step();
    }
    h
}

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

/// Two dots' white discs may not overlap: centres closer than 2·ring_radius (0.032 m) are
/// refused, at and beyond it they are not.
#[test]
fn dots_closer_than_two_ring_radii_are_refused() {
    let pair = |dx: f64| {
        SoftwareCamera::new(Params {
            points: vec![vec![0.0, 0.0, 0.0], vec![dx, 0.0, 0.0]],
            ..Default::default()
        })
    };
    for dx in [0.02, 0.031] {
        let e = pair(dx).err().expect("refused");
        assert!(
            e.message.contains("closer than 2·ring_radius"),
            "{}",
            e.message
        );
    }
    assert!(pair(0.035).is_ok());
    // Exactly 2·ring_radius apart the discs touch and are allowed (binary fractions, no
    // rounding: ring 2⁻⁶ m, centres 2⁻⁵ m apart).
    let touching = SoftwareCamera::new(Params {
        points: vec![vec![0.0, 0.0, 0.0], vec![0.03125, 0.0, 0.0]],
        ring_radius: 0.015625,
        ..Default::default()
    });
    assert!(touching.is_ok(), "{:?}", touching.err().map(|e| e.message));
}

/// The texture's cells have albedos in [0.40, 0.90] (smoothing and bilinear sampling stay inside
/// that range): with the card 1 m in front of the camera (48 px a half side), every pixel of the
/// textured ring between 20 and 40 px from the centre (off the white disc of 12.8 px) has a grey
/// level in [0.40·255, 0.90·255] = [102, 229.5].
#[test]
fn texture_grey_levels_stay_in_the_cells_albedo_range() {
    let h = shoot(Params::default(), 0.01, [0.0, 0.0, 1.0], 1);
    let img = h.outputs[0].as_image().expect("an image");
    let (mut n, mut lo, mut hi) = (0, 255u8, 0u8);
    for r in 240 - 40..240 + 40 {
        for c in 320 - 40..320 + 40 {
            let (du, dv) = (c as i64 - 320, r as i64 - 240);
            if du.abs().max(dv.abs()) < 20 {
                continue;
            }
            let g = img.data[r * 640 + c];
            lo = lo.min(g);
            hi = hi.max(g);
            n += 1;
        }
    }
    assert!(n > 4000);
    assert!(
        (102..=230).contains(&lo) && (102..=230).contains(&hi),
        "{lo}..{hi}"
    );
    assert!(hi > lo, "a texture, not a uniform grey");
    // Cells of 1 cm (8 px) in both directions: the grey varies down a column and along a row
    // of the textured ring (not stripes of one direction).
    let column: Vec<u8> = (200..220).map(|r| img.data[r * 640 + 350]).collect();
    let row: Vec<u8> = (290..310).map(|c| img.data[210 * 640 + c]).collect();
    for (what, px) in [("column", column), ("row", row)] {
        assert!(px.iter().any(|g| *g != px[0]), "{what}: {px:?}");
    }
}

/// The white disc is r < ring_radius, open at its edge. With λ = 1024 px and the card 1 m away
/// (identity pose, no blur or noise) the pixel centres sit on exact binary card coordinates, so
/// the pixel 16 px right of the dot is exactly ring_radius = 2⁻⁶ m away: it shows the texture
/// (albedo ≤ 0.90: ≤ 230), the pixel before it the white disc (0.94·255 → 240).
#[test]
fn the_white_disc_ends_just_before_ring_radius() {
    let h = shoot(
        Params {
            focal_px: 1024.0,
            ring_radius: 0.015625,
            ..Default::default()
        },
        0.01,
        [0.0, 0.0, 1.0],
        1,
    );
    let img = h.outputs[0].as_image().expect("an image");
    let at = |du: i64, dv: i64| img.data[((240 + dv) * 640 + 320 + du) as usize];
    for (du, dv) in [(15, 0), (0, 15), (-15, 0), (0, -15)] {
        assert_eq!(at(du, dv), 240, "({du}, {dv}) px from the dot");
    }
    for (du, dv) in [(16, 0), (0, 16), (-16, 0), (0, -16)] {
        assert!(at(du, dv) <= 230, "({du}, {dv}) px: {}", at(du, dv));
    }
}

/// A dropped frame holds the previous one; the first frame has none to hold, so it is rendered
/// even at a `drop_frames` time (and no drop is counted).
#[test]
fn the_first_frame_is_rendered_even_at_a_drop_time() {
    let shot = |drop_frames: Vec<f64>| {
        let h = shoot(
            Params {
                drop_frames,
                ..Default::default()
            },
            0.01,
            [0.0, 0.0, 1.0],
            1,
        );
        let img = h.outputs[0].as_image().expect("an image").clone();
        (img, h.event_count("frame_dropped"))
    };
    let (free, _) = shot(vec![]);
    let (first, drops) = shot(vec![0.0]);
    assert_eq!(first.frame, 1);
    assert!(first.data == free.data, "the first frame is drawn");
    assert!(first.data.iter().any(|&g| g < 60), "the dot is on it");
    assert_eq!(drops, Some(0));
}

/// A frame is dropped when a `drop_frames` time lies strictly within half a period of it: at
/// dt = 0.25 s (exact binary times) a drop time of 0.375 s, halfway between two frames, drops
/// neither, and 0.3 s drops the frame at 0.25 s.
#[test]
fn a_drop_time_halfway_between_two_frames_drops_neither() {
    let drops = |at: f64| {
        let h = shoot(
            Params {
                drop_frames: vec![at],
                ..Default::default()
            },
            0.25,
            [0.0, 0.0, 1.0],
            4,
        );
        h.event_count("frame_dropped").unwrap()
    };
    assert_eq!(drops(0.375), 0);
    assert_eq!(drops(0.3), 1);
}

/// A card wider than the image and cut by its bottom edge: its box spans every column from
/// row 107 down; it is drawn there (albedo ≥ 0.40: above the background 80) and the rows above
/// stay background.
#[test]
fn a_card_wider_than_the_image_cut_by_its_bottom_edge_is_drawn() {
    for texture_cells in [0, 12] {
        let h = shoot(
            Params {
                card_size: 0.3,
                texture_cells,
                ..Default::default()
            },
            0.01,
            [0.0, 0.1, 0.3],
            1,
        );
        let img = h.outputs[0].as_image().expect("an image");
        let row = |r: usize| &img.data[r * 640..(r + 1) * 640];
        let bg = row(0)[0];
        assert!(
            row(0).iter().chain(row(100)).all(|&g| g == bg),
            "above the card"
        );
        for r in [120, 300, 479] {
            let lit = row(r).iter().filter(|&&g| g > bg + 10).count();
            assert!(
                lit > 600,
                "cells {texture_cells}, row {r}: {lit} card pixels"
            );
        }
    }
}
