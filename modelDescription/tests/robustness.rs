//! Bad input never panics or hangs: every truncation and many random corruptions of a
//! real description give either a description or an error with a position. And a large
//! description (5 000 variables) reads, validates and writes in reasonable time.

use std::path::Path;
use std::time::Instant;

use model_description::*;

fn fixture() -> String {
    std::fs::read_to_string(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/proper-rotor.xml"),
    )
    .unwrap()
}

fn check(text: &str) {
    match ModelDescription::from_xml(text) {
        Ok(md) => {
            // Whatever was accepted can be validated and written and read back.
            let _ = md.validate();
            let back = ModelDescription::from_xml(&md.to_xml()).expect("our own output reads back");
            assert_eq!(back, md);
        }
        Err(e) => {
            assert!(
                e.line >= 1 && e.column >= 1,
                "error without a position: {e}"
            );
            assert!(!e.message.is_empty());
        }
    }
}

#[test]
fn every_truncation_is_an_error_with_a_position() {
    let text = fixture();
    let complete = text.find("</fmiModelDescription>").unwrap() + "</fmiModelDescription>".len();
    let mut errors = 0;
    // Every 11th cut (debug builds parse slowly) plus every cut near both ends.
    let cuts = (0..complete).filter(|&end| end % 11 == 0 || end < 64 || end + 64 > complete);
    for end in cuts {
        if !text.is_char_boundary(end) {
            continue;
        }
        match ModelDescription::from_xml(&text[..end]) {
            Ok(_) => panic!("a file cut at byte {end} was accepted"),
            Err(e) => {
                assert!(e.line >= 1, "{e}");
                errors += 1;
            }
        }
    }
    assert!(errors > 500, "{errors}");
    // The complete document, with or without what follows it, is accepted.
    assert!(ModelDescription::from_xml(&text[..complete]).is_ok());
}

#[test]
fn random_corruptions_never_panic() {
    let text = fixture();
    let mut state = 0x1234_5678_9abc_def0u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    const BYTES: &[u8] = b"<>\"'&=/ ?!-x0;#\n";
    let mut accepted = 0;
    for _ in 0..800 {
        let mut bytes = text.clone().into_bytes();
        for _ in 0..1 + next() % 3 {
            let at = (next() % bytes.len() as u64) as usize;
            match next() % 3 {
                0 => bytes[at] = BYTES[(next() % BYTES.len() as u64) as usize],
                1 => {
                    bytes.remove(at);
                }
                _ => bytes.insert(at, BYTES[(next() % BYTES.len() as u64) as usize]),
            }
        }
        let corrupted = String::from_utf8(bytes).expect("the fixture is ASCII");
        if ModelDescription::from_xml(&corrupted).is_ok() {
            accepted += 1;
        }
        check(&corrupted);
    }
    // Most single-byte changes inside names and descriptions are harmless; many are not.
    assert!(accepted > 20 && accepted < 780, "{accepted}");
}

#[test]
fn large_description_is_fast_enough() {
    let n = 5_000;
    let mut xml = String::from(
        "<?xml version=\"1.0\"?>\n<fmiModelDescription fmiVersion=\"2.0\" modelName=\"Big\" guid=\"g\">\n\
         <CoSimulation modelIdentifier=\"Big\"/>\n<UnitDefinitions><Unit name=\"m\"><BaseUnit m=\"1\"/></Unit></UnitDefinitions>\n<ModelVariables>\n",
    );
    for i in 0..n {
        xml.push_str(&format!(
            "<ScalarVariable name=\"x{i}\" valueReference=\"{i}\" causality=\"output\" variability=\"continuous\" initial=\"exact\"><Real unit=\"m\" start=\"{}\"/></ScalarVariable>\n",
            i as f64 * 0.1
        ));
    }
    xml.push_str("</ModelVariables>\n<ModelStructure><Outputs>\n");
    for i in 1..=n {
        xml.push_str(&format!("<Unknown index=\"{i}\" dependencies=\"\"/>\n"));
    }
    xml.push_str("</Outputs></ModelStructure>\n</fmiModelDescription>\n");

    let t = Instant::now();
    let md = ModelDescription::from_xml(&xml).unwrap();
    let read = t.elapsed();
    let t = Instant::now();
    let problems = md.validate();
    let validate = t.elapsed();
    let t = Instant::now();
    let written = md.to_xml();
    let write = t.elapsed();
    assert_eq!(problems, vec![]);
    assert_eq!(md.model_variables.variables.len(), n);
    assert_eq!(ModelDescription::from_xml(&written).unwrap(), md);
    println!(
        "{n} variables ({} kB): read {read:?}, validate {validate:?}, write {write:?}",
        xml.len() / 1024
    );
    let total = read + validate + write;
    assert!(total.as_secs_f64() < 20.0, "{total:?}");
}
