//! Malformed and unacceptable files: each error says where (line:column) and what was
//! expected; tolerated oddities of real exporters are not errors.

use model_description::{ModelDescription, ParseError};

fn minimal(variables: &str) -> String {
    format!(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n\
         <fmiModelDescription fmiVersion=\"2.0\" modelName=\"M\" guid=\"{{g}}\">\n\
         <CoSimulation modelIdentifier=\"M\"/>\n\
         <ModelVariables>\n{variables}</ModelVariables>\n\
         <ModelStructure/>\n\
         </fmiModelDescription>\n"
    )
}

fn error(xml: &str) -> ParseError {
    match ModelDescription::from_xml(xml) {
        Ok(md) => panic!("accepted: {md:?}"),
        Err(e) => e,
    }
}

#[test]
fn wrong_fmi_version_names_both_versions() {
    let xml = minimal("").replace("fmiVersion=\"2.0\"", "fmiVersion=\"3.0\"");
    let e = error(&xml);
    assert_eq!(e.message, "fmiVersion is '3.0', expected '2.0'");
    assert_eq!((e.line, e.column), (2, 22), "points at the attribute");
    assert_eq!(e.to_string(), "2:22: fmiVersion is '3.0', expected '2.0'");
}

#[test]
fn missing_required_attribute_on_the_root() {
    let e = error(&minimal("").replace(" guid=\"{g}\"", ""));
    assert_eq!(
        e.message,
        "missing required attribute `guid` on `fmiModelDescription`"
    );
    assert_eq!((e.line, e.column), (2, 1));
}

#[test]
fn value_reference_not_an_integer() {
    let vars =
        "  <ScalarVariable name=\"x\" valueReference=\"one\">\n    <Real/>\n  </ScalarVariable>\n";
    let e = error(&minimal(vars));
    assert_eq!(
        e.message,
        "`valueReference` on `ScalarVariable` \"x\" is not an unsigned integer: `one`"
    );
    assert_eq!((e.line, e.column), (5, 28));
}

#[test]
fn negative_value_reference_is_rejected() {
    let vars = "<ScalarVariable name=\"x\" valueReference=\"-1\"><Real/></ScalarVariable>\n";
    assert!(
        error(&minimal(vars))
            .message
            .contains("is not an unsigned integer: `-1`")
    );
}

#[test]
fn bad_start_value_names_the_variable() {
    let vars = "<ScalarVariable name=\"x\" valueReference=\"1\">\n<Real unit=\"m\" start=\"1,5\"/></ScalarVariable>\n";
    let e = error(&minimal(vars));
    assert_eq!(
        e.message,
        "`start` on `Real` of `ScalarVariable` \"x\" is not a number: `1,5`"
    );
    assert_eq!((e.line, e.column), (6, 16));
}

#[test]
fn bad_enumerated_value_lists_the_choices() {
    let vars = "<ScalarVariable name=\"x\" valueReference=\"1\" causality=\"inputs\"><Real/></ScalarVariable>\n";
    let e = error(&minimal(vars));
    assert!(e.message.starts_with("`causality` on `ScalarVariable` \"x\" is not one of `parameter`, `calculatedParameter`, `input`"), "{}", e.message);
    assert!(
        e.message.ends_with("`independent`: `inputs`"),
        "{}",
        e.message
    );
}

#[test]
fn bad_boolean() {
    let vars = "<ScalarVariable name=\"b\" valueReference=\"1\"><Boolean start=\"yes\"/></ScalarVariable>\n";
    let e = error(&minimal(vars));
    assert_eq!(
        e.message,
        "`start` on `Boolean` of `ScalarVariable` \"b\" is not `true` or `false`: `yes`"
    );
}

#[test]
fn variable_without_type_element() {
    let vars = "<ScalarVariable name=\"x\" valueReference=\"1\"></ScalarVariable>\n";
    let e = error(&minimal(vars));
    assert!(
        e.message
            .starts_with("`ScalarVariable` \"x\" has no type element"),
        "{}",
        e.message
    );
    assert_eq!((e.line, e.column), (5, 1));
}

#[test]
fn mismatched_end_tag_has_its_position() {
    let xml = minimal("<ScalarVariable name=\"x\" valueReference=\"1\"><Real/></ScalarVariabl>\n");
    let e = error(&xml);
    assert!(e.message.starts_with("malformed XML"), "{}", e.message);
    assert!(e.message.contains("ScalarVariabl"), "{}", e.message);
    assert_eq!(e.line, 5);
}

#[test]
fn truncated_file() {
    let xml = minimal("");
    let cut = &xml[..xml.find("<ModelStructure").unwrap()];
    let e = error(cut);
    assert!(
        e.message.contains(
            "unexpected end of file: element `<fmiModelDescription>` opened at 2:1 is not closed"
        ),
        "{}",
        e.message
    );
}

#[test]
fn unquoted_attribute() {
    let e = error("<fmiModelDescription fmiVersion=2.0/>");
    assert!(
        e.message.starts_with(
            "malformed XML: attribute value in `<fmiModelDescription>` is not in quotes"
        ),
        "{}",
        e.message
    );
    assert_eq!((e.line, e.column), (1, 33));
}

#[test]
fn not_xml_at_all() {
    let e = error("PK\u{3}\u{4} this is a zip file");
    assert!(
        e.message.contains("text outside the root element"),
        "{}",
        e.message
    );
    assert_eq!((e.line, e.column), (1, 1));
    let e = error("");
    assert!(e.message.contains("no root element"), "{}", e.message);
}

#[test]
fn wrong_root_element() {
    let e = error("<?xml version=\"1.0\"?>\n<fmiModelDescriptio fmiVersion=\"2.0\"/>");
    assert_eq!(
        e.message,
        "root element is `<fmiModelDescriptio>`, expected `<fmiModelDescription>`"
    );
    assert_eq!((e.line, e.column), (2, 1));
}

#[test]
fn missing_model_variables() {
    let xml = minimal("").replace("<ModelVariables>\n</ModelVariables>\n", "");
    let e = error(&xml);
    assert_eq!(
        e.message,
        "missing required element `<ModelVariables>` in `fmiModelDescription`"
    );
}

#[test]
fn duplicate_singleton_element() {
    let xml = minimal("").replace(
        "<CoSimulation modelIdentifier=\"M\"/>",
        "<CoSimulation modelIdentifier=\"M\"/>\n<CoSimulation modelIdentifier=\"N\"/>",
    );
    let e = error(&xml);
    assert_eq!(
        e.message,
        "second `<CoSimulation>` in `fmiModelDescription` (at most one is allowed)"
    );
    assert_eq!((e.line, e.column), (4, 1));
}

#[test]
fn duplicate_attribute() {
    let xml = minimal("").replace("modelName=\"M\"", "modelName=\"M\" modelName=\"N\"");
    let e = error(&xml);
    assert_eq!(
        e.message,
        "malformed XML: duplicate attribute `modelName` on `<fmiModelDescription>`"
    );
    assert_eq!((e.line, e.column), (2, 53));
}

#[test]
fn unknown_entity() {
    let xml = minimal("").replace("modelName=\"M\"", "modelName=\"&nbsp;\"");
    let e = error(&xml);
    assert!(e.message.contains("modelName"), "{}", e.message);
    assert_eq!(e.line, 2);
}

#[test]
fn missing_attribute_in_energy_annotation() {
    let xml = minimal("").replace(
        "<ModelVariables>",
        "<VendorAnnotations><Tool name=\"proper\"><Energy version=\"1\">\n<Element name=\"A\\B\" kind=\"inertia\" removal=\"massless\"/></Energy></Tool></VendorAnnotations>\n<ModelVariables>",
    );
    let e = error(&xml);
    assert_eq!(
        e.message,
        "missing required attribute `domain` on `Element` \"A\\B\""
    );
    assert_eq!((e.line, e.column), (5, 1));
}

#[test]
fn file_errors_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("modelDescription.xml");
    std::fs::write(
        &path,
        minimal("").replace("fmiVersion=\"2.0\"", "fmiVersion=\"1.0\""),
    )
    .unwrap();
    let e = ModelDescription::from_file(&path).unwrap_err();
    assert_eq!(e.file.as_deref(), Some(path.as_path()));
    assert_eq!(
        e.to_string(),
        format!(
            "{}:2:22: fmiVersion is '1.0', expected '2.0'",
            path.display()
        )
    );

    let missing = dir.path().join("nope.xml");
    let e = ModelDescription::from_file(&missing).unwrap_err();
    assert!(
        e.to_string()
            .starts_with(&format!("{}: cannot read the file", missing.display())),
        "{e}"
    );

    std::fs::write(&path, b"<?xml version=\"1.0\"?>\n<a \xff/>").unwrap();
    let e = ModelDescription::from_file(&path).unwrap_err();
    assert!(e.message.contains("not UTF-8"), "{e}");
    assert_eq!((e.line, e.column), (2, 4));
}

#[test]
fn latin1_file_with_non_ascii_text() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("modelDescription.xml");
    let xml = minimal("").replace(
        "<?xml version=\"1.0\" encoding=\"UTF-8\"?>",
        "<?xml version=\"1.0\" encoding=\"ISO-8859-1\"?>",
    );
    let mut bytes = xml
        .replace("modelName=\"M\"", "modelName=\"M\" description=\"DESC\"")
        .into_bytes();
    let at = bytes.windows(4).position(|w| w == b"DESC").unwrap();
    bytes.splice(at..at + 4, [b'K', 0xf6, b'r', b'p', b'e', b'r']); // "Körper" in Latin-1
    std::fs::write(&path, &bytes).unwrap();
    let md = ModelDescription::from_file(&path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(md.description.as_deref(), Some("Körper"));
}

#[test]
fn tolerated_oddities() {
    let xml = "\u{feff}<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n\
        <!DOCTYPE whatever>\n\
        <?vendor-pi some data?>\n\
        <!-- leading comment -->\n\
        <fmiModelDescription   guid = '{g}'\n   modelName=\"M\" fmiVersion=\"2.0\" xmlns:xsi=\"http://www.w3.org/2001/XMLSchema-instance\" futureAttribute=\"x\">\n\
          <!-- comment in the root -->\n\
          <CoSimulation modelIdentifier=\"M\" someVendorFlag=\"true\"><![CDATA[ ignored ]]></CoSimulation>\n\
          <UnknownFutureElement><Whatever/></UnknownFutureElement>\n\
          <VendorAnnotations>\n\
            <Tool name=\"Dymola\"><Dymola><Some weird=\"x\">text<Nested/></Some><Other/></Dymola></Tool>\n\
            <Tool name=\"Empty\"></Tool>\n\
          </VendorAnnotations>\n\
          <ModelVariables>\n\
            <ScalarVariable\n\t valueReference = \" 7 \"\n\t name=\"x\" causality=\"output\" initial=\"exact\">\n\
              <?pi inside?>\n\
              <Real start=\" 1.5 \" unknownAttr=\"1\"/>\n\
              <Annotations><Tool name=\"X\"><Anything deep=\"1\"><Deeper/></Anything></Tool></Annotations>\n\
            </ScalarVariable>\n\
          </ModelVariables>\n\
          <ModelStructure><Outputs><Unknown index=\"1\"/></Outputs></ModelStructure>\n\
        </fmiModelDescription>\n\
        <!-- trailing comment -->\n";
    let md = ModelDescription::from_xml(xml).unwrap_or_else(|e| panic!("{e}"));
    let x = md.variable("x").unwrap();
    assert_eq!(x.value_reference, 7);
    assert_eq!(x.as_real().unwrap().start, Some(1.5));
    assert_eq!(md.vendor_annotations.as_ref().unwrap().tools.len(), 2);
    assert!(md.validate().is_empty(), "{:?}", md.validate());
}

#[test]
fn xs_boolean_and_double_lexical_forms() {
    let vars = "<ScalarVariable name=\"x\" valueReference=\"1\" causality=\"parameter\" variability=\"fixed\"><Real start=\"-INF\" max=\"INF\" nominal=\"1E3\"/></ScalarVariable>\n\
                <ScalarVariable name=\"b\" valueReference=\"1\" causality=\"parameter\" variability=\"fixed\"><Boolean start=\"1\"/></ScalarVariable>\n";
    let md = ModelDescription::from_xml(&minimal(vars)).unwrap_or_else(|e| panic!("{e}"));
    let x = md.variable("x").unwrap().as_real().unwrap();
    assert_eq!(x.start, Some(f64::NEG_INFINITY));
    assert_eq!(x.attributes.max, Some(f64::INFINITY));
    assert_eq!(x.attributes.nominal, Some(1000.0));
    match &md.variable("b").unwrap().kind {
        model_description::VariableKind::Boolean(b) => assert_eq!(b.start, Some(true)),
        other => panic!("{other:?}"),
    }
}

#[test]
fn quick_xml_syntax_errors_point_at_the_fault() {
    // The mismatched closing tag `</b>` starts at line 3, column 6.
    let e = error("<fmiModelDescription>\n  <ModelVariables>\n  <a></b>\n</fmiModelDescription>");
    assert_eq!((e.line, e.column), (3, 6), "{e}");
    assert!(
        e.message.contains("expected `</a>`, but `</b>` was found"),
        "{e}"
    );
    let e = error("<fmiModelDescription>\n<!-- never closed\n");
    assert!(e.message.starts_with("malformed XML"), "{e}");
    assert_eq!(e.line, 2, "{e}");
}
