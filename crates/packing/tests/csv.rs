//! (c) CSV round trip and parsing of the published table (data/ssp_density.csv).

mod common;

use swarm_packing::{
    load_published, parse_reference_csv, write_reference_csv, Provenance, ReferenceError,
    ReferenceRow,
};

#[test]
fn round_trip() {
    let rows = vec![
        ReferenceRow {
            n: 1,
            radius: Some(1.0),
            density: 1.0,
            provenance: Provenance::Published,
            source: "closed form, \"trivial\"".into(),
        },
        ReferenceRow {
            n: 20,
            radius: None,
            density: 0.477,
            provenance: Provenance::Published,
            source: "paper ref. [20]; radius not given".into(),
        },
        ReferenceRow {
            n: 21,
            radius: Some(0.286_832_818_111_437_1),
            density: 21.0 * 0.286_832_818_111_437_1f64.powi(3),
            provenance: Provenance::Computed,
            source: "computed by swarm-packing ssp-reference (starts=3, hops=1, seed=9)".into(),
        },
    ];
    let text = write_reference_csv(&rows);
    assert!(text.starts_with("n,radius,density,provenance,source\n"));
    assert_eq!(parse_reference_csv(&text).unwrap(), rows);
}

#[test]
fn parse_errors_name_the_problem() {
    let h = "n,radius,density,provenance,source\n";
    assert!(matches!(
        parse_reference_csv("n,r\n"),
        Err(ReferenceError::BadHeader { .. })
    ));
    assert_eq!(parse_reference_csv(""), Err(ReferenceError::Empty));
    assert_eq!(
        parse_reference_csv(&format!("{h}1,1,1,guessed,\"x\"\n")),
        Err(ReferenceError::BadValue {
            line: 2,
            column: "provenance",
            value: "guessed".into()
        })
    );
    assert_eq!(
        parse_reference_csv(&format!("{h}1,1,x,computed,\"x\"\n")),
        Err(ReferenceError::BadValue {
            line: 2,
            column: "density",
            value: "x".into()
        })
    );
    assert!(matches!(
        parse_reference_csv(&format!("{h}1,1,1,computed\n")),
        Err(ReferenceError::FieldCount { line: 2, .. })
    ));
    assert_eq!(
        parse_reference_csv(&format!(
            "{h}2,0.5,0.25,computed,\"a\"\n2,0.5,0.25,computed,\"b\"\n"
        )),
        Err(ReferenceError::DuplicateN { line: 3, n: 2 })
    );
}

#[test]
fn parses_the_shared_published_table() {
    let rows = load_published(&common::published_csv()).unwrap();
    let ns: Vec<usize> = rows.iter().map(|r| r.n).collect();
    assert_eq!(
        ns,
        vec![1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 20, 33, 38, 43, 50, 58, 67]
    );
    assert!(rows.iter().all(|r| r.provenance == Provenance::Published));
    let r20 = &rows[12];
    assert_eq!(r20.radius, None);
    assert_eq!(r20.density, 0.477);
    // Quoted source with commas is kept whole.
    assert_eq!(
        rows[9].source,
        "table 'Sphere packing in a sphere' (after Pfoertner 2008), 4 digits"
    );
    assert_eq!(rows[13].radius, Some(0.2487624));
    // Densities agree with n r^3 to the printed precision.
    for r in &rows {
        if let Some(rad) = r.radius {
            let d = r.n as f64 * rad.powi(3);
            assert!(
                (d - r.density).abs() < 5e-4,
                "n={}: {d} vs {}",
                r.n,
                r.density
            );
        }
    }
}
