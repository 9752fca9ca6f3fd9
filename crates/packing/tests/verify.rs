//! (b) `verify()` rejects hand-built invalid packings.

use swarm_packing::{certify, Packing, PackingError};

#[test]
fn rejects_overlap() {
    let p = Packing {
        n: 3,
        radius: 0.3,
        centres: vec![[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [-0.65, 0.0, 0.0]],
    };
    match p.verify() {
        Err(PackingError::Overlap { i: 0, j: 1, depth }) => assert!((depth - 0.1).abs() < 1e-12),
        other => panic!("expected an overlap of spheres 0 and 1, got {other:?}"),
    }
}

#[test]
fn rejects_escape_from_container() {
    let p = Packing {
        n: 2,
        radius: 0.3,
        centres: vec![[0.0, 0.75, 0.0], [0.0, -0.7, 0.0]],
    };
    match p.verify() {
        Err(PackingError::OutsideContainer { index: 0, excess }) => {
            assert!((excess - 0.05).abs() < 1e-12)
        }
        other => panic!("expected sphere 0 outside, got {other:?}"),
    }
}

#[test]
fn rejects_tiny_overlap_and_zero() {
    // Overlap by one part in 1e12 is still an overlap.
    let r = 0.25;
    let p = Packing {
        n: 2,
        radius: r,
        centres: vec![[0.0, 0.0, 0.0], [2.0 * r * (1.0 - 1e-12), 0.0, 0.0]],
    };
    assert!(matches!(p.verify(), Err(PackingError::Overlap { .. })));
    let empty = Packing {
        n: 0,
        radius: 0.5,
        centres: vec![],
    };
    assert_eq!(empty.verify(), Err(PackingError::ZeroSpheres));
    assert!(!format!("{}", PackingError::ZeroSpheres).is_empty());
}

#[test]
fn certify_repairs_an_overlapping_configuration() {
    let c = vec![[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [-0.65, 0.0, 0.0]];
    let p = certify(&c).unwrap();
    assert_eq!(p.verify(), Ok(()));
    assert!(p.radius > 0.0 && p.radius < 0.3);
}
