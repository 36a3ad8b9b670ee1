//! Opening bad FMUs: each gives its specific error naming what is wrong, and leaves
//! nothing behind in the extraction root.

mod common;

use common::{
    Entry, description, description_with, extraction_root, leftovers, mini_binary, options, pack,
};
use fmu_import::{Fmu, ImportError, OpenOptions};

/// Opens `path` under a fresh extraction root, expects an error, and checks the root is empty.
fn open_fails(
    path: &std::path::Path,
    limits: impl FnOnce(OpenOptions) -> OpenOptions,
) -> ImportError {
    let root = extraction_root();
    let error = Fmu::open_with(path, &limits(options(&root))).expect_err("opening must fail");
    eprintln!("{error}");
    assert_eq!(
        leftovers(root.path()),
        Vec::<String>::new(),
        "left behind after: {error}"
    );
    error
}

#[test]
fn a_file_that_is_not_a_zip_is_rejected() {
    let dir = tempfile::tempdir_in(common::scratch()).unwrap();
    let path = dir.path().join("text.fmu");
    std::fs::write(&path, "this is not a zip archive").unwrap();
    let error = open_fails(&path, |o| o);
    assert!(
        matches!(&error, ImportError::NotAZip { path: p, .. } if *p == path),
        "{error:?}"
    );
    let message = error.to_string();
    assert!(
        message.contains("text.fmu") && message.contains("expected a zip archive"),
        "{message}"
    );
}

#[test]
fn a_missing_file_is_an_io_error_naming_it() {
    let error = open_fails(std::path::Path::new("/nonexistent/nothing.fmu"), |o| o);
    assert!(matches!(error, ImportError::Io { .. }), "{error:?}");
    assert!(
        error.to_string().contains("/nonexistent/nothing.fmu"),
        "{error}"
    );
}

#[test]
fn a_zip_slip_entry_is_rejected_before_anything_is_written() {
    let xml = description();
    let (input, path) = pack(&[
        Entry::File("modelDescription.xml", xml.as_bytes()),
        Entry::File("../evil.txt", b"gotcha"),
    ]);
    let error = open_fails(&path, |o| o);
    match &error {
        ImportError::UnsafeEntry { entry, reason, .. } => {
            assert_eq!(entry, "../evil.txt");
            assert!(reason.contains("zip slip"), "{reason}");
        }
        other => panic!("expected UnsafeEntry, got {other:?}"),
    }
    assert!(error.to_string().contains("'../evil.txt'"), "{error}");
    assert!(!common::scratch().join("evil.txt").exists());
    assert!(!input.path().join("evil.txt").exists());
}

#[test]
fn a_nested_zip_slip_with_backslashes_is_rejected() {
    let (_input, path) = pack(&[Entry::File("resources\\..\\..\\evil.txt", b"gotcha")]);
    let error = open_fails(&path, |o| o);
    assert!(
        matches!(&error, ImportError::UnsafeEntry { reason, .. } if reason.contains("zip slip")),
        "{error:?}"
    );
}

#[test]
fn an_absolute_path_entry_is_rejected() {
    let (_input, path) = pack(&[Entry::File("/tmp/proper-absolute-evil.txt", b"gotcha")]);
    let error = open_fails(&path, |o| o);
    match &error {
        ImportError::UnsafeEntry { entry, reason, .. } => {
            assert_eq!(entry, "/tmp/proper-absolute-evil.txt");
            assert!(reason.contains("absolute path"), "{reason}");
        }
        other => panic!("expected UnsafeEntry, got {other:?}"),
    }
    assert!(!std::path::Path::new("/tmp/proper-absolute-evil.txt").exists());
}

#[test]
fn a_symlink_entry_is_rejected() {
    let xml = description();
    let (_input, path) = pack(&[
        Entry::File("modelDescription.xml", xml.as_bytes()),
        Entry::Symlink("binaries/linux64/mini.so", "/etc/passwd"),
    ]);
    let error = open_fails(&path, |o| o);
    match &error {
        ImportError::UnsafeEntry { entry, reason, .. } => {
            assert_eq!(entry, "binaries/linux64/mini.so");
            assert!(reason.contains("symbolic link"), "{reason}");
        }
        other => panic!("expected UnsafeEntry, got {other:?}"),
    }
}

#[test]
fn an_archive_larger_than_the_limit_is_rejected() {
    let big = vec![b'a'; 10_000];
    let (_input, path) = pack(&[
        Entry::File("a.bin", &big[..6000]),
        Entry::File("b.bin", &big[..6000]),
    ]);
    // Each entry fits, the sum does not.
    let error = open_fails(&path, |o| o.max_total_bytes(10_000));
    match &error {
        ImportError::TooLarge { what, limit, .. } => {
            assert_eq!(*limit, 10_000);
            assert_eq!(what, "total uncompressed size");
        }
        other => panic!("expected TooLarge, got {other:?}"),
    }
    let error = open_fails(&path, |o| o.max_total_bytes(5_000));
    assert!(
        matches!(&error, ImportError::TooLarge { what, .. } if what == "entry 'a.bin'"),
        "{error:?}"
    );
    assert!(
        error
            .to_string()
            .contains("exceeds the limit of 5000 bytes"),
        "{error}"
    );
}

#[test]
fn an_archive_with_too_many_entries_is_rejected() {
    let names: Vec<String> = (0..20).map(|i| format!("f{i}.txt")).collect();
    let entries: Vec<Entry<'_>> = names.iter().map(|n| Entry::File(n, b"x")).collect();
    let (_input, path) = pack(&entries);
    let error = open_fails(&path, |o| o.max_entries(10));
    assert!(
        matches!(
            error,
            ImportError::TooManyEntries {
                count: 20,
                limit: 10,
                ..
            }
        ),
        "{error:?}"
    );
}

#[test]
fn a_missing_model_description_is_named() {
    let (_input, path) = pack(&[Entry::File("binaries/linux64/mini.so", b"\x7fELF")]);
    let error = open_fails(&path, |o| o);
    assert!(
        matches!(&error, ImportError::MissingModelDescription { path: p } if *p == path),
        "{error:?}"
    );
    assert!(
        error.to_string().contains("no modelDescription.xml"),
        "{error}"
    );
}

/// Issue 13: an LZMA-compressed modelDescription.xml was reported as "has no
/// modelDescription.xml at its root".
#[test]
fn an_entry_compressed_with_an_unsupported_method_says_so() {
    let xml = description();
    let (_input, path) = pack(&[Entry::File("modelDescription.xml", xml.as_bytes())]);
    common::relabel_compression(&path, 14);
    let error = open_fails(&path, |o| o);
    assert!(
        matches!(&error, ImportError::UnsupportedCompression { entry, .. } if entry == "modelDescription.xml"),
        "{error:?}"
    );
    let message = error.to_string();
    assert!(
        message.contains("compressed with an unsupported method (LZMA, zip method 14)"),
        "{message}"
    );
}

#[test]
fn malformed_xml_is_reported_with_its_position() {
    let xml = "<?xml version=\"1.0\"?>\n<fmiModelDescription fmiVersion=\"2.0\" modelName=\"m\" guid=\"g\">\n  <ModelVariables>\n</fmiModelDescription>\n";
    let (_input, path) = pack(&[Entry::File("modelDescription.xml", xml.as_bytes())]);
    let error = open_fails(&path, |o| o);
    match &error {
        ImportError::Description { source, .. } => assert!(!source.message.is_empty()),
        other => panic!("expected Description, got {other:?}"),
    }
    let message = error.to_string();
    assert!(
        message.contains("test.fmu") && message.contains("modelDescription.xml"),
        "{message}"
    );
}

#[test]
fn fmi_3_is_rejected_as_a_wrong_version() {
    // An FMI 3.0 description does not fit the FMI 2.0 types at all; the version is still
    // what the error must name.
    let xml = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="3.0" modelName="m" instantiationToken="{t}">
  <CoSimulation modelIdentifier="m"/>
  <ModelVariables><Float64 name="x" valueReference="0"/></ModelVariables>
</fmiModelDescription>"#;
    let (_input, path) = pack(&[Entry::File("modelDescription.xml", xml.as_bytes())]);
    let error = open_fails(&path, |o| o);
    assert!(
        matches!(&error, ImportError::WrongFmiVersion { found, .. } if found == "3.0"),
        "{error:?}"
    );
    assert!(
        error
            .to_string()
            .contains("fmiVersion is \"3.0\" but only FMI \"2.0\""),
        "{error}"
    );

    // A description that is FMI 2.0 in shape but says 1.0.
    let xml = description_with("1.0", "{mini-guid-1}", "CoSimulation");
    let (_input, path) = pack(&[Entry::File("modelDescription.xml", xml.as_bytes())]);
    let error = open_fails(&path, |o| o);
    assert!(
        matches!(&error, ImportError::WrongFmiVersion { found, .. } if found == "1.0"),
        "{error:?}"
    );
}

#[test]
fn a_model_exchange_only_fmu_is_not_co_simulation() {
    let xml = description_with("2.0", "{mini-guid-1}", "ModelExchange");
    let binary = mini_binary("mini", &[]);
    let (_input, path) = common::mini_fmu_with(&xml, &binary);
    let error = open_fails(&path, |o| o);
    assert!(
        matches!(
            error,
            ImportError::NotCoSimulation {
                model_exchange: true,
                ..
            }
        ),
        "{error:?}"
    );
    assert!(
        error
            .to_string()
            .contains("no <CoSimulation> element (the FMU is Model Exchange only)"),
        "{error}"
    );
}

#[test]
fn a_description_without_any_interface_is_not_co_simulation() {
    let xml = description().replace(
        r#"<CoSimulation modelIdentifier="mini" canHandleVariableCommunicationStepSize="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true"/>"#,
        "",
    );
    assert!(!xml.contains("CoSimulation"));
    let (_input, path) = pack(&[Entry::File("modelDescription.xml", xml.as_bytes())]);
    let error = open_fails(&path, |o| o);
    assert!(
        matches!(
            error,
            ImportError::NotCoSimulation {
                model_exchange: false,
                ..
            }
        ),
        "{error:?}"
    );
}

#[test]
fn a_missing_linux64_binary_lists_what_is_there() {
    let xml = description();
    let (_input, path) = pack(&[
        Entry::File("modelDescription.xml", xml.as_bytes()),
        Entry::File("binaries/win64/mini.dll", b"MZ"),
        Entry::File("binaries/darwin64/mini.dylib", b"\xcf\xfa"),
    ]);
    let error = open_fails(&path, |o| o);
    match &error {
        ImportError::MissingBinary {
            expected, found, ..
        } => {
            assert_eq!(expected, "binaries/linux64/mini.so");
            assert_eq!(
                found,
                &["binaries/darwin64/mini.dylib", "binaries/win64/mini.dll"]
            );
        }
        other => panic!("expected MissingBinary, got {other:?}"),
    }
    let message = error.to_string();
    assert!(
        message.contains("expected binaries/linux64/mini.so, found binaries/darwin64/mini.dylib"),
        "{message}"
    );
}

#[test]
fn a_model_identifier_with_a_path_is_refused() {
    let xml = description().replace(
        r#"modelIdentifier="mini""#,
        r#"modelIdentifier="../../../usr/lib/evil""#,
    );
    let (_input, path) = pack(&[Entry::File("modelDescription.xml", xml.as_bytes())]);
    let error = open_fails(&path, |o| o);
    assert!(
        matches!(error, ImportError::BadModelIdentifier { .. }),
        "{error:?}"
    );
}

#[test]
fn a_library_missing_one_function_names_the_symbol_and_the_library() {
    let binary = mini_binary("mini-no-dostep", &["-DOMIT_DOSTEP"]);
    let (_input, path) = common::mini_fmu_with(&description(), &binary);
    let error = open_fails(&path, |o| o);
    match &error {
        ImportError::MissingSymbol {
            symbol, library, ..
        } => {
            assert_eq!(*symbol, "fmi2DoStep");
            assert!(
                library.ends_with("binaries/linux64/mini.so"),
                "{}",
                library.display()
            );
        }
        other => panic!("expected MissingSymbol, got {other:?}"),
    }
    let message = error.to_string();
    assert!(
        message.contains("missing required symbol fmi2DoStep") && message.contains("mini.so"),
        "{message}"
    );
}

#[test]
fn a_library_with_an_undefined_symbol_carries_the_loaders_message() {
    // Like a PythonFMU binary loaded without libpython: a data symbol nobody defines.
    let dir = tempfile::tempdir_in(common::scratch()).unwrap();
    let source = dir.path().join("needs_python.c");
    std::fs::write(
        &source,
        "struct _object { long refcount; };\n\
         extern struct _object _Py_NoneStruct;\n\
         __attribute__((visibility(\"default\"))) long fmi2GetTypesPlatform(void) { return _Py_NoneStruct.refcount; }\n",
    )
    .unwrap();
    let binary = common::compile("needs-python", &source, &[]);
    let (_input, path) = common::mini_fmu_with(&description(), &binary);
    let error = open_fails(&path, |o| o);
    match &error {
        ImportError::LoadLibrary { path, detail } => {
            assert!(
                path.ends_with("binaries/linux64/mini.so"),
                "{}",
                path.display()
            );
            assert!(
                detail.contains("undefined symbol: _Py_NoneStruct"),
                "{detail}"
            );
        }
        other => panic!("expected LoadLibrary, got {other:?}"),
    }
    assert!(
        error
            .to_string()
            .contains("undefined symbol: _Py_NoneStruct"),
        "{error}"
    );
}

#[test]
fn a_binary_that_is_not_a_library_is_a_load_error() {
    let (_input, path) = common::mini_fmu_with(&description(), b"not an ELF file");
    let error = open_fails(&path, |o| o);
    assert!(
        matches!(&error, ImportError::LoadLibrary { detail, .. } if !detail.is_empty()),
        "{error:?}"
    );
}

/// `read_model_description` (used to check an SSP's components) reads the description
/// alone, with `Fmu::open`'s checks of it, from an archive or a folder; no binary needed.
#[test]
fn the_description_alone_is_read_with_the_same_checks() {
    let (_dir, path) = pack(&[Entry::File(
        "modelDescription.xml",
        description().as_bytes(),
    )]);
    let md = fmu_import::read_model_description(&path).unwrap();
    assert_eq!(md.fmi_version, "2.0");
    let folder = tempfile::tempdir_in(common::scratch()).unwrap();
    std::fs::write(folder.path().join("modelDescription.xml"), description()).unwrap();
    assert_eq!(
        fmu_import::read_model_description(folder.path()).unwrap(),
        md
    );
    let (_dir, fmi3) = pack(&[Entry::File(
        "modelDescription.xml",
        description_with("3.0", "{g}", "").as_bytes(),
    )]);
    let e = fmu_import::read_model_description(&fmi3).unwrap_err();
    assert!(matches!(e, ImportError::WrongFmiVersion { .. }), "{e}");
    let (_dir, none) = pack(&[Entry::File("other.txt", b"x")]);
    let e = fmu_import::read_model_description(&none).unwrap_err();
    assert!(
        matches!(e, ImportError::MissingModelDescription { .. }),
        "{e}"
    );
}

/// Issue 27 item 20: an archive cut short after an archive stored inside it (an SSP
/// truncated after one of its FMUs) was read as that inner archive: the zip reader takes
/// the last end-of-central-directory record in the file, the inner FMU's. It is refused
/// as truncated, naming the file, and nothing is extracted.
#[test]
fn an_archive_cut_after_an_archive_stored_in_it_is_refused_as_truncated() {
    let xml = description();
    let (_inner_dir, inner) = pack(&[Entry::File("modelDescription.xml", xml.as_bytes())]);
    let inner = std::fs::read(inner).unwrap();
    let dir = tempfile::tempdir_in(common::scratch()).unwrap();
    let path = dir.path().join("system.ssp");
    let mut zip = zip::ZipWriter::new(std::fs::File::create(&path).unwrap());
    let stored =
        zip::write::SimpleFileOptions::default().compression_method(zip::CompressionMethod::Stored);
    zip.start_file("SystemStructure.ssd", stored).unwrap();
    std::io::Write::write_all(&mut zip, b"<ssd/>").unwrap();
    zip.start_file("resources/unit.fmu", stored).unwrap();
    std::io::Write::write_all(&mut zip, &inner).unwrap();
    zip.finish().unwrap();
    // Cut right after the inner archive's bytes: the outer central directory is gone.
    let bytes = std::fs::read(&path).unwrap();
    let end = bytes
        .windows(inner.len())
        .position(|w| w == inner.as_slice())
        .unwrap()
        + inner.len();
    std::fs::write(&path, &bytes[..end]).unwrap();
    let root = extraction_root();
    let error = fmu_import::extract_archive(&path, &options(&root))
        .expect_err("a truncated archive must not extract");
    assert!(
        matches!(&error, ImportError::Truncated { path: p, .. } if *p == path),
        "{error:?}"
    );
    let message = error.to_string();
    assert!(
        message.contains("system.ssp: the archive is truncated or corrupt"),
        "{message}"
    );
    assert_eq!(leftovers(root.path()), Vec::<String>::new());
}
