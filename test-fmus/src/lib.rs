//! FMI 2.0 co-simulation FMUs written in C the way third-party tools write them, packed
//! on demand for tests and benchmarks. The binary is compiled by `build.rs`; the
//! `modelDescription.xml` is written here (one source of truth for the variables).
//!
//! [`write_wide`]: the "Wide" FMU (`c/wide.c`): Real, Integer and Boolean inputs echoed
//! to outputs, a time output, a step counter, a `stop_at` parameter at which it ends the
//! simulation itself (FMI 2.0 section 4.2.3), and [`WIDE_EXTRA`] more outputs of every
//! base type (String included), as a third-party FMU has.
//!
//! [`write_feedthrough`]: the "Feedthrough" FMU (`c/feedthrough.c`), modelled on the
//! Modelica Reference FMUs' Feedthrough: an input of every base type (Enumeration
//! included, values 1 and 2 only) passed to an output of the same type, and
//! [`FEED_EXTRA`] more input/output pairs of each type (String included); its `instances`
//! output counts the instances alive in its loaded library.
//!
//! [`write_faulty`]: the "Faulty" FMU (`c/faulty.c`): embedded-style C with its state in
//! globals (so `canBeInstantiatedOnlyOncePerProcess`, FMI 2.0 section 4.3.1), an
//! integrator `x' = u`, FMU state get/set/serialize, and a `fault` parameter that makes
//! the first `fmi2DoStep` from `t >= fault_at` segfault, abort, hang or `exit(3)`, after
//! logging what it is about to do.

use std::io::Write;
use std::path::Path;

/// The Wide FMU's GUID (checked by its `fmi2Instantiate`).
pub const WIDE_GUID: &str = "{wide-fixture-1}";

/// Extra outputs of each base type in the Wide FMU (`r_k`, `i_k`, `b_k`, `s_k`).
pub const WIDE_EXTRA: usize = 16;

/// The Feedthrough FMU's GUID.
pub const FEEDTHROUGH_GUID: &str = "{feedthrough-fixture-1}";

/// Extra input/output pairs of each base type in the Feedthrough FMU (`r_in_k -> r_out_k`,
/// `i_`, `b_`, `s_`; value references 100 + k and 200 + k).
pub const FEED_EXTRA: usize = 24;

const FEEDTHROUGH_SO: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/feedthrough.so"));
const WIDE_SO: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/wide.so"));
const FAULTY_SO: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/faulty.so"));

/// The C source of the Wide FMU (for benchmarks that build their own host loop).
pub fn wide_source() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/c/wide.c"))
}

/// The Wide FMU's shared library.
pub fn wide_binary() -> &'static [u8] {
    WIDE_SO
}

/// The Wide FMU's model description.
pub fn wide_description() -> String {
    let mut vars = String::new();
    let mut index = 0;
    let mut outputs = Vec::new();
    let mut add = |xml: String, output: bool, vars: &mut String| {
        index += 1;
        vars.push_str(&xml);
        if output {
            outputs.push(index);
        }
    };
    let real_out = |name: &str, vr: usize, unit: &str| {
        format!(
            "    <ScalarVariable name=\"{name}\" valueReference=\"{vr}\" causality=\"output\" variability=\"continuous\" initial=\"calculated\"><Real{}/></ScalarVariable>\n",
            if unit.is_empty() {
                String::new()
            } else {
                format!(" unit=\"{unit}\"")
            }
        )
    };
    add(
        "    <ScalarVariable name=\"u\" valueReference=\"0\" causality=\"input\" variability=\"continuous\"><Real start=\"0\"/></ScalarVariable>\n".into(),
        false,
        &mut vars,
    );
    add(
        "    <ScalarVariable name=\"ud\" valueReference=\"1\" causality=\"input\" variability=\"discrete\"><Real start=\"0\"/></ScalarVariable>\n".into(),
        false,
        &mut vars,
    );
    add(real_out("y", 2, ""), true, &mut vars);
    add(
        "    <ScalarVariable name=\"yd\" valueReference=\"3\" causality=\"output\" variability=\"discrete\" initial=\"calculated\"><Real/></ScalarVariable>\n".into(),
        true,
        &mut vars,
    );
    add(real_out("t", 4, "s"), true, &mut vars);
    add(
        "    <ScalarVariable name=\"stop_at\" valueReference=\"5\" causality=\"parameter\" variability=\"fixed\" initial=\"exact\"><Real start=\"1e300\" unit=\"s\"/></ScalarVariable>\n".into(),
        false,
        &mut vars,
    );
    add(
        "    <ScalarVariable name=\"ui\" valueReference=\"0\" causality=\"input\" variability=\"discrete\"><Integer start=\"0\"/></ScalarVariable>\n".into(),
        false,
        &mut vars,
    );
    add(
        "    <ScalarVariable name=\"yi\" valueReference=\"1\" causality=\"output\" variability=\"discrete\" initial=\"calculated\"><Integer/></ScalarVariable>\n".into(),
        true,
        &mut vars,
    );
    add(
        "    <ScalarVariable name=\"n\" valueReference=\"2\" causality=\"output\" variability=\"discrete\" initial=\"calculated\"><Integer/></ScalarVariable>\n".into(),
        true,
        &mut vars,
    );
    add(
        "    <ScalarVariable name=\"ub\" valueReference=\"0\" causality=\"input\" variability=\"discrete\"><Boolean start=\"false\"/></ScalarVariable>\n".into(),
        false,
        &mut vars,
    );
    add(
        "    <ScalarVariable name=\"yb\" valueReference=\"1\" causality=\"output\" variability=\"discrete\" initial=\"calculated\"><Boolean/></ScalarVariable>\n".into(),
        true,
        &mut vars,
    );
    for k in 0..WIDE_EXTRA {
        let vr = 100 + k;
        add(real_out(&format!("r_{k}"), vr, ""), true, &mut vars);
        add(
            format!(
                "    <ScalarVariable name=\"i_{k}\" valueReference=\"{vr}\" causality=\"output\" variability=\"discrete\" initial=\"calculated\"><Integer/></ScalarVariable>\n"
            ),
            true,
            &mut vars,
        );
        add(
            format!(
                "    <ScalarVariable name=\"b_{k}\" valueReference=\"{vr}\" causality=\"output\" variability=\"discrete\" initial=\"calculated\"><Boolean/></ScalarVariable>\n"
            ),
            true,
            &mut vars,
        );
        add(
            format!(
                "    <ScalarVariable name=\"s_{k}\" valueReference=\"{vr}\" causality=\"output\" variability=\"discrete\" initial=\"calculated\"><String/></ScalarVariable>\n"
            ),
            true,
            &mut vars,
        );
    }
    let unknowns: String = outputs
        .iter()
        .map(|i| format!("      <Unknown index=\"{i}\" dependencies=\"\"/>\n"))
        .collect();
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Wide" guid="{WIDE_GUID}" generationTool="hand-written C (test-fmus)">
  <CoSimulation modelIdentifier="wide" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="10" stepSize="0.1"/>
  <ModelVariables>
{vars}  </ModelVariables>
  <ModelStructure>
    <Outputs>
{unknowns}    </Outputs>
    <InitialUnknowns>
{unknowns}    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"#
    )
}

/// Writes the Wide FMU to `path`.
pub fn write_wide(path: &Path) -> std::io::Result<()> {
    write_fmu(path, &wide_description(), "wide", WIDE_SO)
}

/// The Feedthrough FMU's shared library.
pub fn feedthrough_binary() -> &'static [u8] {
    FEEDTHROUGH_SO
}

/// The Feedthrough FMU's model description.
pub fn feedthrough_description() -> String {
    // (name, vr, causality, variability, type element)
    let mut vars: Vec<(String, usize, &str, &str, String)> = vec![
        (
            "Float64_fixed_parameter".into(),
            1,
            "parameter",
            "fixed",
            "<Real start=\"0\"/>".into(),
        ),
        (
            "Float64_tunable_parameter".into(),
            2,
            "parameter",
            "tunable",
            "<Real start=\"0\"/>".into(),
        ),
        (
            "Float64_continuous_input".into(),
            3,
            "input",
            "continuous",
            "<Real start=\"0\"/>".into(),
        ),
        (
            "Float64_continuous_output".into(),
            4,
            "output",
            "continuous",
            "<Real/>".into(),
        ),
        (
            "Float64_discrete_input".into(),
            5,
            "input",
            "discrete",
            "<Real start=\"0\"/>".into(),
        ),
        (
            "Float64_discrete_output".into(),
            6,
            "output",
            "discrete",
            "<Real/>".into(),
        ),
        (
            "time_reached".into(),
            7,
            "output",
            "continuous",
            "<Real unit=\"s\"/>".into(),
        ),
        (
            "Int32_input".into(),
            1,
            "input",
            "discrete",
            "<Integer start=\"0\"/>".into(),
        ),
        (
            "Int32_output".into(),
            2,
            "output",
            "discrete",
            "<Integer/>".into(),
        ),
        (
            "Enumeration_input".into(),
            3,
            "input",
            "discrete",
            "<Enumeration declaredType=\"Option\" start=\"1\"/>".into(),
        ),
        (
            "Enumeration_output".into(),
            4,
            "output",
            "discrete",
            "<Enumeration declaredType=\"Option\"/>".into(),
        ),
        (
            "instances".into(),
            5,
            "output",
            "discrete",
            "<Integer/>".into(),
        ),
        (
            "Boolean_input".into(),
            1,
            "input",
            "discrete",
            "<Boolean start=\"false\"/>".into(),
        ),
        (
            "Boolean_output".into(),
            2,
            "output",
            "discrete",
            "<Boolean/>".into(),
        ),
        (
            "String_parameter".into(),
            1,
            "parameter",
            "fixed",
            "<String start=\"Set me!\"/>".into(),
        ),
    ];
    for (t, element, start) in [
        ("r", "Real", " start=\"0\""),
        ("i", "Integer", " start=\"0\""),
        ("b", "Boolean", " start=\"false\""),
        ("s", "String", " start=\"\""),
    ] {
        let variability = if t == "r" { "continuous" } else { "discrete" };
        for k in 0..FEED_EXTRA {
            vars.push((
                format!("{t}_in_{k}"),
                100 + k,
                "input",
                variability,
                format!("<{element}{start}/>"),
            ));
            vars.push((
                format!("{t}_out_{k}"),
                200 + k,
                "output",
                variability,
                format!("<{element}/>"),
            ));
        }
    }
    let mut xml = String::new();
    let mut unknowns = String::new();
    for (i, (name, vr, causality, variability, element)) in vars.iter().enumerate() {
        let initial = match *causality {
            "output" => " initial=\"calculated\"",
            "parameter" => " initial=\"exact\"",
            _ => "",
        };
        xml.push_str(&format!(
            "    <ScalarVariable name=\"{name}\" valueReference=\"{vr}\" causality=\"{causality}\" variability=\"{variability}\"{initial}>{element}</ScalarVariable>\n"
        ));
        if *causality == "output" {
            unknowns.push_str(&format!("      <Unknown index=\"{}\"/>\n", i + 1));
        }
    }
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Feedthrough" guid="{FEEDTHROUGH_GUID}" generationTool="hand-written C (test-fmus)">
  <CoSimulation modelIdentifier="feedthrough" canHandleVariableCommunicationStepSize="true"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <TypeDefinitions>
    <SimpleType name="Option">
      <Enumeration>
        <Item name="Option 1" value="1" description="First option"/>
        <Item name="Option 2" value="2" description="Second option"/>
      </Enumeration>
    </SimpleType>
  </TypeDefinitions>
  <DefaultExperiment startTime="0" stopTime="2" stepSize="0.1"/>
  <ModelVariables>
{xml}  </ModelVariables>
  <ModelStructure>
    <Outputs>
{unknowns}    </Outputs>
    <InitialUnknowns>
{unknowns}    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"#
    )
}

/// Writes the Feedthrough FMU to `path`.
pub fn write_feedthrough(path: &Path) -> std::io::Result<()> {
    write_fmu(
        path,
        &feedthrough_description(),
        "feedthrough",
        FEEDTHROUGH_SO,
    )
}

/// The faults the Faulty FMU can be asked for (its `fault` parameter).
pub const FAULTS: [&str; 5] = ["none", "segfault", "abort", "hang", "exit"];

/// The Faulty FMU's model description.
pub fn faulty_description() -> String {
    r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="Faulty" guid="{faulty-fixture-1}" generationTool="hand-written C (test-fmus)">
  <CoSimulation modelIdentifier="faulty" canHandleVariableCommunicationStepSize="true" canBeInstantiatedOnlyOncePerProcess="true" canGetAndSetFMUstate="true" canSerializeFMUstate="true"/>
  <UnitDefinitions>
    <Unit name="s"><BaseUnit s="1"/></Unit>
  </UnitDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.01"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="x" valueReference="1" causality="output" variability="continuous" initial="exact"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="t" valueReference="2" causality="output" variability="continuous" initial="calculated"><Real unit="s"/></ScalarVariable>
    <ScalarVariable name="fault_at" valueReference="3" causality="parameter" variability="fixed" initial="exact"><Real start="1e300" unit="s"/></ScalarVariable>
    <ScalarVariable name="n" valueReference="0" causality="output" variability="discrete" initial="calculated"><Integer/></ScalarVariable>
    <ScalarVariable name="fault" valueReference="0" causality="parameter" variability="fixed" initial="exact"><String start="none"/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies=""/>
      <Unknown index="3" dependencies=""/>
      <Unknown index="5" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="3" dependencies=""/>
      <Unknown index="5" dependencies=""/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
"#
    .to_string()
}

/// Writes the Faulty FMU to `path`.
pub fn write_faulty(path: &Path) -> std::io::Result<()> {
    write_fmu(path, &faulty_description(), "faulty", FAULTY_SO)
}

/// Writes the fault chain's FMUs (`Faulty.fmu`, `Wide.fmu`) and its input table (`u.csv`,
/// u = 2 for 10 s) into `dir`.
pub fn write_fault_chain(dir: &Path) -> std::io::Result<()> {
    write_faulty(&dir.join("Faulty.fmu"))?;
    write_wide(&dir.join("Wide.fmu"))?;
    std::fs::write(dir.join("u.csv"), "time,u\n0,2\n10,2\n")
}

/// The fault chain's system file (1 s at 0.1 s steps): the table drives Faulty, whose
/// state feeds Wide; Faulty does `fault` at t = 0.5 s, and `faulty_lines` (such as
/// `isolation = "process"`) are added to its unit entry.
pub fn fault_chain_system(fault: &str, faulty_lines: &str) -> String {
    format!(
        r#"
[experiment]
stop_time = 1.0
step = 0.1
[[units]]
name = "Faulty"
fmu = "Faulty.fmu"
parameters = {{ fault = "{fault}", fault_at = 0.5 }}
{faulty_lines}
[[units]]
name = "Wide"
fmu = "Wide.fmu"
[[tables]]
name = "drive"
file = "u.csv"
[[connections]]
from = "drive.u"
to = "Faulty.u"
[[connections]]
from = "Faulty.x"
to = "Wide.u"
[record]
variables = ["Faulty.x", "Wide.y"]
"#
    )
}

fn write_fmu(path: &Path, description: &str, id: &str, binary: &[u8]) -> std::io::Result<()> {
    let mut zip = zip::ZipWriter::new(std::fs::File::create(path)?);
    let options = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated);
    zip.start_file("modelDescription.xml", options)?;
    zip.write_all(description.as_bytes())?;
    zip.start_file(format!("binaries/linux64/{id}.so"), options)?;
    zip.write_all(binary)?;
    zip.finish()?;
    Ok(())
}
