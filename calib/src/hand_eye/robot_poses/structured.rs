//! JSON and YAML robot-pose files, read through one small tree so that both
//! accept the same layouts: a sequence of poses (objects of named values,
//! 4×4 or 3×4 nested matrices, flat number arrays) or one pose object.

use super::locate::{json_element_lines, yaml_item_lines};
use super::record::{canonical_name, matrix_name, unnamed_columns, Located, RawValue, Record};
use super::RotationConvention;
use crate::hand_eye::error::{Location, RobotPoseProblem};

/// The part of a JSON or YAML document a pose can be read from.
enum Node {
    Number(f64),
    Text(String),
    List(Vec<Node>),
    Map(Vec<(String, Node)>),
}

impl Node {
    fn from_json(value: &serde_json::Value) -> Node {
        use serde_json::Value;
        match value {
            Value::Number(number) => number
                .as_f64()
                .map_or_else(|| Node::Text(number.to_string()), Node::Number),
            Value::String(text) => Node::Text(text.clone()),
            Value::Array(items) => Node::List(items.iter().map(Node::from_json).collect()),
            Value::Object(map) => Node::Map(
                map.iter()
                    .map(|(key, value)| (canonical_name(key), Node::from_json(value)))
                    .collect(),
            ),
            other => Node::Text(other.to_string()),
        }
    }

    fn from_yaml(value: &serde_yaml::Value) -> Node {
        use serde_yaml::Value;
        match value {
            Value::Number(number) => number
                .as_f64()
                .map_or_else(|| Node::Text(number.to_string()), Node::Number),
            Value::String(text) => Node::Text(text.clone()),
            Value::Sequence(items) => Node::List(items.iter().map(Node::from_yaml).collect()),
            Value::Mapping(map) => Node::Map(
                map.iter()
                    .map(|(key, value)| (canonical_name(&yaml_scalar(key)), Node::from_yaml(value)))
                    .collect(),
            ),
            Value::Tagged(tagged) => Node::from_yaml(&tagged.value),
            other => Node::Text(yaml_scalar(other)),
        }
    }

    /// A 4×4 or 3×4 matrix written as nested rows.
    fn is_matrix(&self) -> bool {
        let Node::List(rows) = self else { return false };
        (rows.len() == 3 || rows.len() == 4)
            && rows
                .iter()
                .all(|row| matches!(row, Node::List(values) if values.len() == 4 && values.iter().all(Node::is_scalar)))
    }

    fn is_scalar(&self) -> bool {
        matches!(self, Node::Number(_) | Node::Text(_))
    }
}

fn yaml_scalar(value: &serde_yaml::Value) -> String {
    match value {
        serde_yaml::Value::String(text) => text.clone(),
        serde_yaml::Value::Number(number) => number.to_string(),
        serde_yaml::Value::Bool(flag) => flag.to_string(),
        serde_yaml::Value::Null => "null".to_string(),
        other => format!("{other:?}"),
    }
}

/// The poses of a JSON document.
pub(super) fn json_records(
    text: &str,
    convention: RotationConvention,
) -> Result<Vec<Record>, Located> {
    let value: serde_json::Value = serde_json::from_str(text).map_err(|error| {
        Located::new(
            Location::Line(error.line()),
            RobotPoseProblem::Syntax {
                message: error.to_string(),
            },
        )
    })?;
    records_of(
        Node::from_json(&value),
        &json_element_lines(text),
        convention,
    )
}

/// The poses of a YAML document.
pub(super) fn yaml_records(
    text: &str,
    convention: RotationConvention,
) -> Result<Vec<Record>, Located> {
    let value: serde_yaml::Value = serde_yaml::from_str(text).map_err(|error| {
        let location = error
            .location()
            .map_or(Location::File, |location| Location::Line(location.line()));
        Located::new(
            location,
            RobotPoseProblem::Syntax {
                message: error.to_string(),
            },
        )
    })?;
    records_of(Node::from_yaml(&value), &yaml_item_lines(text), convention)
}

/// One pose (an object or a lone matrix) or a sequence of them; `lines` are
/// the sequence items' lines when they could be found.
fn records_of(
    root: Node,
    lines: &[usize],
    convention: RotationConvention,
) -> Result<Vec<Record>, Located> {
    if root.is_matrix() || matches!(root, Node::Map(_)) {
        return Ok(vec![record_of(root, Location::File, convention)?]);
    }
    let Node::List(items) = root else {
        return Err(Located::new(Location::File, RobotPoseProblem::NotAPose));
    };
    let lines_known = lines.len() == items.len();
    items
        .into_iter()
        .enumerate()
        .map(|(index, item)| {
            let location = if lines_known {
                Location::Line(lines[index])
            } else {
                Location::Entry(index + 1)
            };
            record_of(item, location, convention)
        })
        .collect()
}

fn record_of(
    node: Node,
    location: Location,
    convention: RotationConvention,
) -> Result<Record, Located> {
    let raw = |node: Node| match node {
        Node::Number(value) => Ok(RawValue::Number(value)),
        Node::Text(text) => Ok(RawValue::Text(text)),
        Node::List(_) | Node::Map(_) => Err(Located::new(location, RobotPoseProblem::NotAPose)),
    };
    let nested_matrix = node.is_matrix();
    let fields: Vec<(String, RawValue)> = if nested_matrix {
        let Node::List(rows) = node else {
            return Err(Located::new(location, RobotPoseProblem::NotAPose));
        };
        let mut fields = Vec::new();
        for row in rows {
            let Node::List(values) = row else {
                return Err(Located::new(location, RobotPoseProblem::NotAPose));
            };
            for value in values {
                fields.push((matrix_name(fields.len()), raw(value)?));
            }
        }
        fields
    } else {
        match node {
            Node::Map(entries) => entries
                .into_iter()
                .map(|(name, value)| Ok((name, raw(value)?)))
                .collect::<Result<_, Located>>()?,
            Node::List(values) if values.iter().all(Node::is_scalar) => {
                let names = unnamed_columns(values.len(), convention)
                    .map_err(|problem| Located::new(location, problem))?;
                names
                    .into_iter()
                    .zip(values)
                    .map(|(name, value)| Ok((name, raw(value)?)))
                    .collect::<Result<_, Located>>()?
            }
            _ => return Err(Located::new(location, RobotPoseProblem::NotAPose)),
        }
    };
    Ok(Record {
        location,
        fields,
        nested_matrix,
    })
}
