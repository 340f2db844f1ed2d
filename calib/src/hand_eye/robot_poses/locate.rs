//! Lines of the items of a top-level JSON array or YAML sequence, so that
//! errors can name a line: the parsed trees keep no positions.

/// The line (from 1) where each element of a top-level JSON array starts;
/// empty when the document is not an array.
pub(super) fn json_element_lines(text: &str) -> Vec<usize> {
    let mut lines = Vec::new();
    let mut line = 1;
    let mut depth = 0usize;
    let mut in_string = false;
    let mut escaped = false;
    let mut expecting_element = false;
    let mut top_is_array = false;
    for character in text.chars() {
        if character == '\n' {
            line += 1;
        }
        if in_string {
            match (escaped, character) {
                (true, _) => escaped = false,
                (false, '\\') => escaped = true,
                (false, '"') => in_string = false,
                _ => {}
            }
            continue;
        }
        if character.is_whitespace() {
            continue;
        }
        if depth == 1 && top_is_array && expecting_element && character != ']' {
            lines.push(line);
            expecting_element = false;
        }
        match character {
            '"' => in_string = true,
            '[' | '{' => {
                if depth == 0 {
                    top_is_array = character == '[';
                    expecting_element = true;
                }
                depth += 1;
            }
            ']' | '}' => depth = depth.saturating_sub(1),
            ',' if depth == 1 => expecting_element = true,
            _ => {}
        }
    }
    lines
}

/// The line (from 1) of each item of a top-level YAML block sequence: the
/// lines starting with `- ` at the smallest indentation any such line has.
pub(super) fn yaml_item_lines(text: &str) -> Vec<usize> {
    let items: Vec<(usize, usize)> = text
        .lines()
        .enumerate()
        .filter_map(|(index, content)| {
            let trimmed = content.trim_start();
            let is_item = trimmed == "-" || trimmed.starts_with("- ");
            is_item.then(|| (index + 1, content.len() - trimmed.len()))
        })
        .collect();
    let Some(indent) = items.iter().map(|(_, indent)| *indent).min() else {
        return Vec::new();
    };
    items
        .into_iter()
        .filter(|(_, item_indent)| *item_indent == indent)
        .map(|(line, _)| line)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_the_lines_of_json_array_elements() {
        let text = "[\n  {\"a\": \"x,]\"},\n  [[1, 2],\n   [3, 4]],\n\n  5\n]";
        assert_eq!(json_element_lines(text), vec![2, 3, 6]);
        assert!(json_element_lines("{\"a\": [1, 2]}").is_empty());
        assert!(json_element_lines("[]").is_empty());
    }

    #[test]
    fn finds_the_lines_of_top_level_yaml_items() {
        let text = "# poses\n- x: 1\n  y: 2\n- - [1, 0]\n  - [0, 1]\n-\n  x: 3\n";
        assert_eq!(yaml_item_lines(text), vec![2, 4, 6]);
    }
}
