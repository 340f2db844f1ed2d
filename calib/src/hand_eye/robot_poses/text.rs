//! Line-oriented robot-pose files: CSV with a header naming the columns, and
//! plain whitespace-separated numbers, one pose per line.

use super::record::{canonical_name, check_columns, unnamed_columns, Located, RawValue, Record};
use super::RotationConvention;
use crate::hand_eye::error::{Location, RobotPoseProblem};

/// The non-blank, non-comment lines with their numbers from 1.
fn content_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.trim_start_matches('\u{feff}')
        .lines()
        .enumerate()
        .map(|(index, line)| (index + 1, line.trim()))
        .filter(|(_, line)| !line.is_empty() && !line.starts_with('#'))
}

/// CSV: the first line names the columns; every other line is one pose.
pub(super) fn csv_records(
    text: &str,
    convention: RotationConvention,
) -> Result<Vec<Record>, Located> {
    let mut lines = content_lines(text);
    let Some((header_line, header)) = lines.next() else {
        return Ok(Vec::new());
    };
    let names: Vec<String> = header.split(',').map(canonical_name).collect();
    if names.iter().any(|name| name.parse::<f64>().is_ok()) {
        return Err(Located::new(
            Location::Line(header_line),
            RobotPoseProblem::NoHeader,
        ));
    }
    check_columns(&names, convention)
        .map_err(|problem| Located::new(Location::Line(header_line), problem))?;
    let mut records = Vec::new();
    for (line, content) in lines {
        let values: Vec<&str> = content.split(',').collect();
        if values.len() != names.len() {
            return Err(Located::new(
                Location::Line(line),
                RobotPoseProblem::WrongCount {
                    found: values.len(),
                    expected: names.len(),
                    what: "one per header column".to_string(),
                },
            ));
        }
        let fields = names
            .iter()
            .zip(values)
            .map(|(name, value)| {
                let unquoted = value.trim().trim_matches('"');
                (name.clone(), RawValue::Text(unquoted.to_string()))
            })
            .collect();
        records.push(Record {
            location: Location::Line(line),
            fields,
            nested_matrix: false,
        });
    }
    Ok(records)
}

/// Plain text: whitespace- (or comma-) separated numbers, as many as the
/// declared convention has (16 for a row-major 4×4 matrix).
pub(super) fn whitespace_records(
    text: &str,
    convention: RotationConvention,
) -> Result<Vec<Record>, Located> {
    let mut records = Vec::new();
    for (line, content) in content_lines(text) {
        let values: Vec<&str> = content
            .split(|c: char| c.is_whitespace() || c == ',')
            .filter(|value| !value.is_empty())
            .collect();
        let names = unnamed_columns(values.len(), convention)
            .map_err(|problem| Located::new(Location::Line(line), problem))?;
        let fields = names
            .into_iter()
            .zip(values)
            .map(|(name, value)| (name, RawValue::Text(value.to_string())))
            .collect();
        records.push(Record {
            location: Location::Line(line),
            fields,
            nested_matrix: false,
        });
    }
    Ok(records)
}
