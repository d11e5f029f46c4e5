use std::fs::File;
use std::io::BufReader;

use super::*;
use crate::config::GenConfig;
use crate::generate::generate_candidates;
use crate::synthetic::noisy_cylinder;

fn decode(path: &Path) -> (u32, u32, Vec<u8>) {
    let decoder = png::Decoder::new(BufReader::new(File::open(path).unwrap()));
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!(info.color_type, png::ColorType::Rgb);
    buf.truncate(info.buffer_size());
    (info.width, info.height, buf)
}

fn has_colour(rgb: &[u8], c: [u8; 3]) -> bool {
    rgb.chunks_exact(3).any(|p| p == c)
}

#[test]
fn png_is_a_valid_image_of_the_requested_size() {
    let (cloud, _) = noisy_cylinder(0.012, 0.13, 3000, 0.0005, 3);
    let set = generate_candidates(
        &cloud,
        &GenConfig {
            num_centroids: 60,
            ..GenConfig::default()
        },
        1,
    )
    .unwrap();
    let labels: Vec<Label> = (0..set.candidates.len())
        .map(|i| Label::ALL[i % 4])
        .collect();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("img").join("labels.png");
    render_labels(&cloud, &set.candidates, &labels, &path, 640, 360).unwrap();
    let (w, h, rgb) = decode(&path);
    assert_eq!((w, h), (640, 360));
    for label in Label::ALL {
        assert!(has_colour(&rgb, label.colour()), "{label:?} missing");
    }
    assert!(
        has_colour(&rgb, CLOUD) && has_colour(&rgb, [0, 0, 0]),
        "cloud and legend text drawn"
    );
}

#[test]
fn tiny_image_without_candidates_still_decodes() {
    let (cloud, _) = noisy_cylinder(0.012, 0.13, 100, 0.0005, 3);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("small.png");
    render_labels(&cloud, &[], &[], &path, 33, 47).unwrap();
    let (w, h, rgb) = decode(&path);
    assert_eq!((w, h), (33, 47));
    assert!(has_colour(&rgb, CLOUD));
}

#[test]
fn bad_arguments_are_refused() {
    let (cloud, _) = noisy_cylinder(0.012, 0.13, 300, 0.0005, 3);
    let set = generate_candidates(
        &cloud,
        &GenConfig {
            num_centroids: 10,
            ..GenConfig::default()
        },
        1,
    )
    .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("x.png");
    let err =
        render_labels(&cloud, &set.candidates, &[Label::Success], &path, 100, 100).unwrap_err();
    assert!(
        matches!(err, RenderError::LabelCount { labels: 1, .. }),
        "{err}"
    );
    let err = render_labels(&cloud, &[], &[], &path, 10, 100).unwrap_err();
    assert!(matches!(err, RenderError::TooSmall { .. }), "{err}");
    let empty = PointCloud {
        points: vec![],
        viewpoints: vec![],
    };
    assert!(matches!(
        render_labels(&empty, &[], &[], &path, 100, 100),
        Err(RenderError::Cloud(_))
    ));
    assert!(!path.exists());
}
