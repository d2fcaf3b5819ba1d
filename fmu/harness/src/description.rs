//! What the harness needs from `modelDescription.xml`: the FMI version, the
//! GUID that `fmi2Instantiate` checks (FMI 3: the instantiation token), the
//! model identifier (the shared library's file name) and each variable's
//! value reference and type, in either FMI 2.0 (`<ScalarVariable>` with a
//! type element) or FMI 3.0 (one element per variable, named by its type)
//! form.
//!
//! The harness finds variables by name, as an importer does, so it keeps
//! working when value references or types in the FMU's variable table change.
//! The file is written by the FMU's own generator, so a small reader of start
//! tags and their attributes is enough; it refuses what it cannot read
//! instead of guessing.

use std::collections::HashMap;
use std::fmt;

/// The FMI type of a variable, as declared.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VariableType {
    /// `<Real>` (FMI 2).
    Real,
    /// `<Integer>` (FMI 2).
    Integer,
    /// `<Enumeration>`, accessed as Integer (FMI 2).
    Enumeration,
    /// `<Boolean>` (FMI 2).
    Boolean,
    /// `<String>` (FMI 2 and 3).
    String,
    /// `<Float64>` (FMI 3).
    Float64,
    /// `<Int32>` (FMI 3).
    Int32,
    /// `<UInt64>` (FMI 3).
    UInt64,
}

impl fmt::Display for VariableType {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Real => "Real",
            Self::Integer => "Integer",
            Self::Enumeration => "Enumeration",
            Self::Boolean => "Boolean",
            Self::String => "String",
            Self::Float64 => "Float64",
            Self::Int32 => "Int32",
            Self::UInt64 => "UInt64",
        })
    }
}

/// One declared variable.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Variable {
    /// Value reference.
    pub value_reference: u32,
    /// Declared type.
    pub value_type: VariableType,
}

/// The parts of a model description the harness uses.
#[derive(Debug)]
pub struct ModelDescription {
    /// `fmiVersion`, e.g. "2.0".
    pub fmi_version: String,
    /// `guid` (FMI 2) or `instantiationToken` (FMI 3).
    pub guid: String,
    /// `modelIdentifier` of `<CoSimulation>`.
    pub model_identifier: String,
    /// Variables by name.
    pub variables: HashMap<String, Variable>,
}

impl ModelDescription {
    /// Reads an FMI 2.0 or FMI 3.0 model description.
    pub fn parse(xml: &str) -> Result<Self, String> {
        let mut fmi_version = None;
        let mut guid = None;
        let mut model_identifier = None;
        let mut variables = HashMap::new();
        // The ScalarVariable whose type element has not been seen yet.
        let mut open: Option<(String, u32)> = None;
        let mut rest = xml;
        while let Some(at) = rest.find('<') {
            rest = &rest[at + 1..];
            let end = rest
                .find('>')
                .ok_or_else(|| "modelDescription.xml: unterminated tag".to_owned())?;
            let tag = &rest[..end];
            rest = &rest[end + 1..];
            if tag.starts_with(['?', '!', '/']) {
                continue;
            }
            let (element, attributes) = split_tag(tag)?;
            match element {
                "fmiModelDescription" => {
                    let version = required(&attributes, element, "fmiVersion")?;
                    let token = if version.starts_with('3') {
                        "instantiationToken"
                    } else {
                        "guid"
                    };
                    guid = Some(required(&attributes, element, token)?);
                    fmi_version = Some(version);
                }
                // FMI 3: the element is the type (fixed-size types this FMU
                // does not use are not read).
                "Float64" | "Int32" | "UInt64" | "String"
                    if fmi_version.as_deref().is_some_and(|v| v.starts_with('3')) =>
                {
                    let name = required(&attributes, element, "name")?;
                    let vr = required(&attributes, element, "valueReference")?;
                    let value_reference = vr.parse::<u32>().map_err(|_| {
                        format!("modelDescription.xml: {name} has valueReference {vr:?}")
                    })?;
                    let value_type = match element {
                        "Float64" => VariableType::Float64,
                        "Int32" => VariableType::Int32,
                        "UInt64" => VariableType::UInt64,
                        _ => VariableType::String,
                    };
                    declare(&mut variables, name, value_reference, value_type)?;
                }
                "CoSimulation" => {
                    model_identifier = Some(required(&attributes, element, "modelIdentifier")?);
                }
                "ScalarVariable" => {
                    let name = required(&attributes, element, "name")?;
                    let vr = required(&attributes, element, "valueReference")?;
                    let vr = vr.parse::<u32>().map_err(|_| {
                        format!("modelDescription.xml: {name} has valueReference {vr:?}")
                    })?;
                    if let Some((unfinished, _)) = open.replace((name, vr)) {
                        return Err(format!(
                            "modelDescription.xml: variable {unfinished} has no type element"
                        ));
                    }
                }
                "Real" | "Integer" | "Enumeration" | "Boolean" | "String" => {
                    if let Some((name, value_reference)) = open.take() {
                        let value_type = match element {
                            "Real" => VariableType::Real,
                            "Integer" => VariableType::Integer,
                            "Enumeration" => VariableType::Enumeration,
                            "Boolean" => VariableType::Boolean,
                            _ => VariableType::String,
                        };
                        declare(&mut variables, name, value_reference, value_type)?;
                    }
                }
                _ => {}
            }
        }
        if let Some((name, _)) = open {
            return Err(format!(
                "modelDescription.xml: variable {name} has no type element"
            ));
        }
        let missing = |what: &str| format!("modelDescription.xml: no {what}");
        Ok(Self {
            fmi_version: fmi_version.ok_or_else(|| missing("fmiModelDescription element"))?,
            guid: guid.ok_or_else(|| missing("guid"))?,
            model_identifier: model_identifier
                .ok_or_else(|| missing("CoSimulation modelIdentifier"))?,
            variables,
        })
    }

    /// The variable called `name`.
    pub fn variable(&self, name: &str) -> Result<Variable, String> {
        self.variables
            .get(name)
            .copied()
            .ok_or_else(|| format!("the FMU declares no variable {name:?}"))
    }
}

/// Adds one variable, refusing a second declaration of its name.
fn declare(
    variables: &mut HashMap<String, Variable>,
    name: String,
    value_reference: u32,
    value_type: VariableType,
) -> Result<(), String> {
    let variable = Variable {
        value_reference,
        value_type,
    };
    match variables.insert(name.clone(), variable) {
        Some(_) => Err(format!(
            "modelDescription.xml: variable {name} is declared twice"
        )),
        None => Ok(()),
    }
}

/// A start tag's attributes: (name, unescaped value).
type Attributes<'a> = Vec<(&'a str, String)>;

/// Splits `element a="1" b="2" /` into the element name and its attributes.
fn split_tag(tag: &str) -> Result<(&str, Attributes<'_>), String> {
    let tag = tag.strip_suffix('/').unwrap_or(tag);
    let name_end = tag.find(char::is_whitespace).unwrap_or(tag.len());
    let (element, mut rest) = tag.split_at(name_end);
    let mut attributes = Vec::new();
    loop {
        rest = rest.trim_start();
        if rest.is_empty() {
            return Ok((element, attributes));
        }
        let bad = || format!("modelDescription.xml: cannot read the attributes of <{element}>");
        let eq = rest.find('=').ok_or_else(bad)?;
        let key = rest[..eq].trim();
        let after = rest[eq + 1..].trim_start();
        let quote = after.chars().next().filter(|q| *q == '"' || *q == '\'');
        let quote = quote.ok_or_else(bad)?;
        let close = after[1..].find(quote).ok_or_else(bad)?;
        attributes.push((key, unescape(&after[1..=close])));
        rest = &after[close + 2..];
    }
}

fn required(attributes: &[(&str, String)], element: &str, key: &str) -> Result<String, String> {
    attributes
        .iter()
        .find(|(k, _)| *k == key)
        .map(|(_, v)| v.clone())
        .ok_or_else(|| format!("modelDescription.xml: <{element}> has no {key} attribute"))
}

fn unescape(text: &str) -> String {
    text.replace("&lt;", "<")
        .replace("&gt;", ">")
        .replace("&quot;", "\"")
        .replace("&apos;", "'")
        .replace("&amp;", "&")
}

#[cfg(test)]
mod tests {
    use super::*;

    const XML: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="m" guid="{abc-1}">
  <CoSimulation modelIdentifier="stopgo" canGetAndSetFMUstate="true"/>
  <!-- a comment with <tags> is skipped -->
  <ModelVariables>
    <ScalarVariable name="road" valueReference="0" causality="parameter">
      <Enumeration declaredType="Road" start="0"/>
    </ScalarVariable>
    <ScalarVariable name="position[3]" valueReference='1003' description="a &lt; b &amp; c">
      <Real unit="m"/>
    </ScalarVariable>
    <ScalarVariable name="steps" valueReference="207"><Integer/></ScalarVariable>
  </ModelVariables>
</fmiModelDescription>
"#;

    #[test]
    fn reads_guid_identifier_and_variables() {
        let d = ModelDescription::parse(XML).unwrap();
        assert_eq!(d.fmi_version, "2.0");
        assert_eq!(d.guid, "{abc-1}");
        assert_eq!(d.model_identifier, "stopgo");
        assert_eq!(d.variables.len(), 3);
        assert_eq!(
            d.variable("road").unwrap(),
            Variable {
                value_reference: 0,
                value_type: VariableType::Enumeration
            }
        );
        assert_eq!(d.variable("position[3]").unwrap().value_reference, 1003);
        assert_eq!(
            d.variable("steps").unwrap().value_type,
            VariableType::Integer
        );
        assert!(d.variable("speed[3]").unwrap_err().contains("speed[3]"));
    }

    #[test]
    fn reads_fmi3_descriptions() {
        let xml = r#"<fmiModelDescription fmiVersion="3.0" instantiationToken="{t-3}">
  <CoSimulation modelIdentifier="stopgo"/>
  <ModelVariables>
    <UInt64 name="vehicles" valueReference="1" start="100"/>
    <String name="positions" valueReference="7"><Start value=""/></String>
    <Float64 name="speed" valueReference="2000"><Dimension valueReference="1"/></Float64>
    <Int32 name="steps" valueReference="207"/>
  </ModelVariables>
</fmiModelDescription>"#;
        let d = ModelDescription::parse(xml).unwrap();
        assert_eq!((d.fmi_version.as_str(), d.guid.as_str()), ("3.0", "{t-3}"));
        assert_eq!(d.variables.len(), 4);
        assert_eq!(
            d.variable("speed").unwrap(),
            Variable {
                value_reference: 2000,
                value_type: VariableType::Float64
            }
        );
        assert_eq!(
            d.variable("vehicles").unwrap().value_type,
            VariableType::UInt64
        );
        assert!(
            ModelDescription::parse(&xml.replace(" instantiationToken=\"{t-3}\"", "")).is_err()
        );
    }

    #[test]
    fn refuses_what_it_cannot_read() {
        let no_type = XML.replace("<Integer/>", "");
        assert!(
            ModelDescription::parse(&no_type)
                .unwrap_err()
                .contains("steps has no type element")
        );
        let twice = XML.replace("position[3]", "road");
        assert!(
            ModelDescription::parse(&twice)
                .unwrap_err()
                .contains("road is declared twice")
        );
        let bad_vr = XML.replace("valueReference=\"207\"", "valueReference=\"x\"");
        assert!(ModelDescription::parse(&bad_vr).is_err());
        let no_guid = XML.replace(" guid=\"{abc-1}\"", "");
        assert!(
            ModelDescription::parse(&no_guid)
                .unwrap_err()
                .contains("guid")
        );
    }
}
