//! `modelDescription.xml` and `documentation/index.html`, written from the
//! variable table.
//!
//! Nothing here is maintained by hand: [`model_description_xml`] walks
//! [`variables()`](crate::variables::variables) and the enumeration types, and
//! the GUID is a hash of the rest of the document, so it changes exactly when
//! the interface does. `fmu/build.sh` writes both files through the
//! `stopgo-fmu-description` binary; `fmi2Instantiate` checks the GUID it is
//! given against [`guid`].

use crate::fmi3::{Type3, Variable3, variables3};
use crate::logging::Category;
use crate::variables::{Causality, Initial, Value, ValueType, Variable, variables};
use std::fmt::Write;
use std::sync::LazyLock;
use stopgo_kernel::Params;

/// The FMU's model identifier: the shared library is
/// `binaries/<platform>/stopgo.so`.
pub const MODEL_IDENTIFIER: &str = "stopgo";

/// Stop time of the DefaultExperiment, s (400 steps of the default tau).
pub const DEFAULT_STOP_TIME: f64 = 600.0;

const GUID_PLACEHOLDER: &str = "@GUID@";

static DESCRIPTION: LazyLock<(String, String)> = LazyLock::new(|| with_token(render));

/// A description rendered by `render` with its GUID (or instantiation
/// token): a hash of the document with a placeholder in the token's place.
fn with_token(render: fn(&str) -> String) -> (String, String) {
    let template = render(GUID_PLACEHOLDER);
    let token = guid_of(&template);
    (template.replace(GUID_PLACEHOLDER, &token), token)
}

/// The complete `modelDescription.xml`.
pub fn model_description_xml() -> &'static str {
    &DESCRIPTION.0
}

/// The GUID of this build's interface.
pub fn guid() -> &'static str {
    &DESCRIPTION.1
}

/// FNV-1a over the document with two offset bases, formatted as a GUID.
fn guid_of(text: &str) -> String {
    let fnv = |basis: u64| {
        text.bytes().fold(basis, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01B3)
        })
    };
    let a = fnv(0xCBF2_9CE4_8422_2325);
    let b = fnv(0x6C62_272E_07BB_0142);
    format!(
        "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
        a >> 32,
        (a >> 16) & 0xFFFF,
        a & 0xFFFF,
        b >> 48,
        b & 0xFFFF_FFFF_FFFF
    )
}

/// Escapes text for an XML or HTML attribute or element.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// A start value as the XML writes it (Reals in Rust's shortest round-trip form).
pub fn format_value(value: &Value) -> String {
    match value {
        Value::Real(v) => format!("{v}"),
        Value::Integer(v) => v.to_string(),
        Value::Boolean(v) => v.to_string(),
        Value::String(s) => s.clone(),
    }
}

fn type_element(var: &Variable) -> String {
    let mut attrs = String::new();
    if let Some(codes) = &var.codes {
        let _ = write!(attrs, " min=\"{}\" max=\"{}\"", codes.min(), codes.max());
    }
    if let Some(unit) = var.unit {
        let _ = write!(attrs, " unit=\"{}\"", escape(unit));
    }
    if let Some(start) = &var.start {
        let _ = write!(attrs, " start=\"{}\"", escape(&format_value(start)));
    }
    let name = match var.value_type {
        ValueType::Real => "Real",
        ValueType::Integer => "Integer",
        ValueType::Boolean => "Boolean",
        ValueType::String => "String",
    };
    format!("<{name}{attrs}/>")
}

/// The attributes of `fmiModelDescription` after the version and the GUID
/// (or instantiation token), the same in both FMI versions.
fn header_attributes() -> String {
    format!(
        "description=\"Newell's car-following model with white-noise perception error \
         (Martinez, ITSC 2023): a platoon behind a leader or a ring, seven vehicle kinds\"\n  \
         version=\"{v}\" generationTool=\"stopgo-fmu {v}\" license=\"MIT OR Apache-2.0\"",
        v = env!("CARGO_PKG_VERSION"),
    )
}

/// `UnitDefinitions`, `LogCategories` and `DefaultExperiment`: the same
/// elements in both FMI versions' descriptions.
fn units_categories_experiment(x: &mut String) {
    let tau = Params::default().time_gap;
    x.push_str(
        "  <UnitDefinitions>\n    <Unit name=\"m\"><BaseUnit m=\"1\"/></Unit>\n    \
         <Unit name=\"m/s\"><BaseUnit m=\"1\" s=\"-1\"/></Unit>\n    \
         <Unit name=\"s\"><BaseUnit s=\"1\"/></Unit>\n  </UnitDefinitions>\n",
    );
    x.push_str("  <LogCategories>\n");
    for c in Category::ALL {
        let _ = writeln!(
            x,
            "    <Category name=\"{}\" description=\"{}\"/>",
            c.name(),
            escape(c.description())
        );
    }
    x.push_str("  </LogCategories>\n");
    let _ = writeln!(
        x,
        "  <DefaultExperiment startTime=\"0\" stopTime=\"{DEFAULT_STOP_TIME}\" stepSize=\"{tau}\"/>"
    );
}

fn render(guid: &str) -> String {
    let mut x = String::with_capacity(1 << 20);
    x.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        x,
        "<fmiModelDescription fmiVersion=\"2.0\" modelName=\"stopgo\" guid=\"{guid}\"\n  \
         {}\n  variableNamingConvention=\"structured\" numberOfEventIndicators=\"0\">",
        header_attributes()
    );
    let _ = writeln!(
        x,
        "  <CoSimulation modelIdentifier=\"{MODEL_IDENTIFIER}\" needsExecutionTool=\"false\" \
         canHandleVariableCommunicationStepSize=\"true\" canInterpolateInputs=\"false\" \
         maxOutputDerivativeOrder=\"0\" canRunAsynchronuously=\"false\" \
         canBeInstantiatedOnlyOncePerProcess=\"false\" canNotUseMemoryManagementFunctions=\"true\" \
         canGetAndSetFMUstate=\"true\" canSerializeFMUstate=\"true\" \
         providesDirectionalDerivative=\"false\"/>"
    );
    units_categories_experiment(&mut x);
    x.push_str("  <ModelVariables>\n");
    let mut outputs = Vec::new();
    let mut initial_unknowns = Vec::new();
    for (i, var) in variables().iter().enumerate() {
        let index = i + 1;
        let initial = var
            .initial
            .map(|init| format!(" initial=\"{}\"", init.name()))
            .unwrap_or_default();
        let _ = writeln!(
            x,
            "    <!-- {index} --><ScalarVariable name=\"{}\" valueReference=\"{}\" \
             description=\"{}\" causality=\"{}\" variability=\"{}\"{initial}>{}</ScalarVariable>",
            escape(&var.name),
            var.value_reference,
            escape(&var.description),
            var.causality.name(),
            var.variability.name(),
            type_element(var),
        );
        if var.causality == Causality::Output {
            outputs.push(index);
        }
        let calculated = var.initial == Some(Initial::Calculated);
        if calculated
            && matches!(
                var.causality,
                Causality::Output | Causality::CalculatedParameter
            )
        {
            initial_unknowns.push(index);
        }
    }
    x.push_str("  </ModelVariables>\n  <ModelStructure>\n    <Outputs>\n");
    for i in &outputs {
        let _ = writeln!(x, "      <Unknown index=\"{i}\"/>");
    }
    x.push_str("    </Outputs>\n    <InitialUnknowns>\n");
    for i in &initial_unknowns {
        let _ = writeln!(x, "      <Unknown index=\"{i}\"/>");
    }
    x.push_str("    </InitialUnknowns>\n  </ModelStructure>\n</fmiModelDescription>\n");
    x
}

static DESCRIPTION3: LazyLock<(String, String)> = LazyLock::new(|| with_token(render3));

/// The complete FMI 3.0 `modelDescription.xml` of `stopgo-fmi3.fmu`: the
/// same table as [`model_description_xml`], with the per-vehicle quantities
/// as arrays (see [`crate::fmi3`]).
pub fn model_description_xml_fmi3() -> &'static str {
    &DESCRIPTION3.0
}

/// The FMI 3 description's `instantiationToken` (a hash of the rest of it,
/// as [`guid`] is of the FMI 2 one).
pub fn instantiation_token() -> &'static str {
    &DESCRIPTION3.1
}

fn variable3_element(var: &Variable3) -> String {
    let ty = var.value_type.name();
    let mut attrs = format!(
        "name=\"{}\" valueReference=\"{}\" description=\"{}\" causality=\"{}\"",
        escape(&var.name),
        var.value_reference,
        escape(&var.description()),
        var.causality(),
    );
    let Some(table) = var.variable else {
        return format!("<{ty} {attrs} variability=\"continuous\" unit=\"s\"/>");
    };
    let _ = write!(attrs, " variability=\"{}\"", table.variability.name());
    if let Some(init) = table.initial {
        let _ = write!(attrs, " initial=\"{}\"", init.name());
    }
    if let Some(codes) = &table.codes {
        let _ = write!(attrs, " min=\"{}\" max=\"{}\"", codes.min(), codes.max());
    }
    if var.value_type == Type3::UInt64 {
        let _ = write!(attrs, " min=\"1\" max=\"{}\"", crate::variables::CAPACITY);
    }
    if let Some(unit) = table.unit {
        let _ = write!(attrs, " unit=\"{}\"", escape(unit));
    }
    let mut children = String::new();
    match (&table.start, var.array) {
        (Some(Value::String(s)), _) => {
            let _ = write!(children, "<Start value=\"{}\"/>", escape(s));
        }
        (Some(start), None) => {
            let _ = write!(attrs, " start=\"{}\"", escape(&format_value(start)));
        }
        (_, _) => {}
    }
    if var.array.is_some() {
        let _ = write!(
            children,
            "<Dimension valueReference=\"{}\"/>",
            crate::variables::Param::Vehicles.index()
        );
    }
    if children.is_empty() {
        format!("<{ty} {attrs}/>")
    } else {
        format!("<{ty} {attrs}>{children}</{ty}>")
    }
}

fn render3(token: &str) -> String {
    let mut x = String::with_capacity(1 << 16);
    x.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    let _ = writeln!(
        x,
        "<fmiModelDescription fmiVersion=\"3.0\" modelName=\"stopgo\" \
         instantiationToken=\"{token}\"\n  {}\n  variableNamingConvention=\"structured\">",
        header_attributes()
    );
    let _ = writeln!(
        x,
        "  <CoSimulation modelIdentifier=\"{MODEL_IDENTIFIER}\" needsExecutionTool=\"false\" \
         canBeInstantiatedOnlyOncePerProcess=\"false\" canGetAndSetFMUState=\"true\" \
         canSerializeFMUState=\"true\" providesDirectionalDerivatives=\"false\" \
         providesAdjointDerivatives=\"false\" canHandleVariableCommunicationStepSize=\"true\" \
         maxOutputDerivativeOrder=\"0\" providesIntermediateUpdate=\"false\" \
         mightReturnEarlyFromDoStep=\"false\" canReturnEarlyAfterIntermediateUpdate=\"false\" \
         hasEventMode=\"false\"/>"
    );
    units_categories_experiment(&mut x);
    x.push_str("  <ModelVariables>\n");
    let mut outputs = Vec::new();
    let mut initial_unknowns = Vec::new();
    for var in variables3() {
        let _ = writeln!(x, "    {}", variable3_element(var));
        let Some(table) = var.variable else { continue };
        if table.causality == Causality::Output {
            outputs.push(var.value_reference);
        }
        if table.initial == Some(Initial::Calculated) {
            initial_unknowns.push(var.value_reference);
        }
    }
    x.push_str("  </ModelVariables>\n  <ModelStructure>\n");
    for vr in &outputs {
        let _ = writeln!(x, "    <Output valueReference=\"{vr}\"/>");
    }
    for vr in &initial_unknowns {
        let _ = writeln!(x, "    <InitialUnknown valueReference=\"{vr}\"/>");
    }
    x.push_str("  </ModelStructure>\n</fmiModelDescription>\n");
    x
}

/// `documentation/index.html` of `stopgo-fmi3.fmu`: [`documentation_html`]
/// (the same table and the same behaviour) with what FMI 3 does otherwise.
pub fn documentation_html_fmi3() -> String {
    let note = "<h2>FMI 3.0</h2>\n<p>This is the FMI 3.0 co-simulation FMU. Every FMI 2 \
        function named below has its FMI 3 counterpart (<code>fmi3DoStep</code>, \
        <code>fmi3GetFloat64</code>, ...; start and stop time are arguments of \
        <code>fmi3EnterInitializationMode</code>). The per-vehicle quantities are arrays of \
        <code>vehicles</code> elements (a UInt64 structural parameter): element j is vehicle j \
        on the ring and follower j + 1 on the open road; the open road's leader is \
        <code>leader_position</code> and <code>leader_speed_now</code>. The table below lists \
        the FMI 2 view, one row per array.</p>\n";
    documentation_html().replacen("<h2>Stepping</h2>", &format!("{note}<h2>Stepping</h2>"), 1)
}

/// `documentation/index.html`: how to use the FMU, and the variable table.
pub fn documentation_html() -> String {
    let tau = Params::default().time_gap;
    let mut h = String::with_capacity(1 << 20);
    let _ = write!(
        h,
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">\
         <title>stopgo FMU</title></head><body>\n<h1>stopgo {version}: FMI 2.0 co-simulation</h1>\n\
         <p>Newell's simplified car-following model with a white-noise perception error \
         (I. Mart&iacute;nez, IEEE ITSC 2023) on an open road behind an exogenous leader or on a \
         ring, with seven vehicle kinds. The FMU drives the stopgo kernel's own step, so a run \
         here gives the same bits as <code>stopgo run</code> with the same scenario, seed and \
         run index.</p>\n\
         <h2>Stepping</h2>\n<ul>\
         <li>The kernel's step is the time gap <code>time_gap</code> (default {tau} s, at \
         least {min_tau} s) and is never sub-stepped: the kernel steps at the instants \
         <code>startTime + k * time_gap</code>. <code>fmi2DoStep(t, h)</code> accepts any \
         <code>h &gt; 0</code>, moves the FMU's time to <code>t + h</code> and runs every kernel \
         step whose instant lies in <code>(t, t + h]</code>; outputs hold between instants. An \
         instant counts as reached when it is at most <code>{tol:e} * time_gap</code> (plus a \
         few ulps of the times) after <code>t + h</code>; the same tolerance applies to \
         <code>currentCommunicationPoint</code>. At the instants the outputs are those of \
         <code>stopgo run</code>, bit for bit.</li>\
         <li>Bounded work: one <code>fmi2DoStep</code> takes at most <code>max_kernel_steps</code> \
         kernel steps (default {max_steps}); a longer step, a step of 0 or less, or one with \
         <code>t + h == t</code> in floating point returns fmi2Error and changes nothing.</li>\
         <li>The input <code>leader_speed</code> (open road only; ignored on the ring, but \
         checked alike) is sampled at each instant: a value set at an instant is that \
         instant's, a value set between instants takes effect at the next one. The leader \
         drives at the input's value, its start value until set: V(22 m) = 9.667 m/s, whatever \
         <code>initial_spacing</code> is (set it to V(initial_spacing) for an equilibrium start \
         with another spacing, as <code>stopgo run</code> does by default).</li>\
         <li>Choice parameters (<code>road</code>, <code>kind</code>, <code>placement</code>, \
         <code>group_aggregation</code>, <code>guard</code>) are Integer codes with <code>min</code>, \
         <code>max</code> and the codes listed in their description, so that importers that \
         ignore Enumerations (libcosim, Ecos) can set them. <code>guard</code> also takes \
         the old Boolean through <code>fmi2SetBoolean</code>: true is exact, false is off.</li>\
         <li>Noise: <code>sigma</code> is the constant intensity while \
         <code>sigma_points = 0</code>; with <code>sigma_points = n</code> (at most 16) the \
         pairs <code>sigma_speed[k]</code>, <code>sigma_value[k]</code>, k &lt; n, are the \
         sigma(v) table.</li>\
         <li>Parameters are checked at <code>fmi2ExitInitializationMode</code>; an invalid value \
         gives fmi2Error and a log line naming the variable, the value and what is allowed.</li>\
         <li>FMU states can be got, set, serialized and deserialized: a versioned byte format \
         with a CRC-32 over its payload, every field validated on deserialization (a corrupt \
         or crafted state is refused with fmi2Error naming the field).</li>\
         <li>Capacity: {cap} vehicles. Per-vehicle arrays are numbered as in the model: on the \
         open road vehicle 0 is the leader and followers are 1..N; on the ring vehicles are \
         0..N-1. Elements with no vehicle read NaN (Reals) or -1 (<code>vehicle_kind</code>); so \
         do the leader's <code>spacing</code>, <code>speed_std</code> and \
         <code>vehicle_kind</code>.</li>\
         <li>Seed: <code>seed_hi</code> and <code>seed_lo</code> are the two 32-bit halves of \
         the 64-bit seed of <code>stopgo run --seed</code>.</li></ul>\n\
         <h2>Log categories</h2>\n<ul>",
        version = env!("CARGO_PKG_VERSION"),
        tol = crate::instance::STEP_TOLERANCE,
        min_tau = crate::instance::MIN_TIME_GAP,
        max_steps = crate::variables::DEFAULT_MAX_KERNEL_STEPS,
        cap = crate::variables::CAPACITY,
    );
    for c in Category::ALL {
        let _ = write!(
            h,
            "<li><code>{}</code>: {}</li>",
            c.name(),
            escape(c.description())
        );
    }
    h.push_str(
        "</ul>\n<h2>Variables</h2>\n<table border=\"1\"><tr><th>name</th><th>vr</th>\
         <th>type</th><th>causality</th><th>variability</th><th>start</th><th>unit</th>\
         <th>description</th></tr>\n",
    );
    for var in variables() {
        // One row per array rather than 401: the first element stands for all.
        if var.name.ends_with(']') && !var.name.ends_with("[0]") {
            continue;
        }
        let name = var
            .name
            .strip_suffix("[0]")
            .map(|n| format!("{n}[0..={}]", crate::variables::CAPACITY))
            .unwrap_or_else(|| var.name.clone());
        let ty = match &var.codes {
            Some(codes) => format!("Integer ({})", codes.listing()),
            None => var.value_type.access().name().to_owned(),
        };
        let _ = writeln!(
            h,
            "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>\
             <td>{}</td><td>{}</td><td>{}</td></tr>",
            escape(&name),
            var.value_reference,
            escape(&ty),
            var.causality.name(),
            var.variability.name(),
            var.start
                .as_ref()
                .map(|v| escape(&format_value(v)))
                .unwrap_or_default(),
            var.unit.unwrap_or(""),
            escape(&var.description),
        );
    }
    h.push_str("</table>\n</body></html>\n");
    h
}
