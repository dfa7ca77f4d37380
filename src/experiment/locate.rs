//! Source positions of every node of a YAML file, by field path (`axes.particles[2]`), so
//! that errors found after parsing still name file, line and column. Imports saphyr-parser.

use std::collections::HashMap;

use saphyr_parser::{Event, Parser};

/// Line (1-based) and column (1-based) of each node, keyed by its field path; a mapping key's
/// entry points at the key, `path#value` at its value.
#[derive(Debug, Clone, Default)]
pub struct Locations {
    map: HashMap<String, (usize, usize)>,
}

enum Frame {
    Map { path: String, key: Option<String> },
    Seq { path: String, index: usize },
}

fn child(parent: &str, key: &str) -> String {
    if parent.is_empty() {
        key.to_string()
    } else {
        format!("{parent}.{key}")
    }
}

impl Locations {
    /// Index a YAML text; syntax errors leave the index partial (the parser reports them).
    pub fn index(text: &str) -> Self {
        let mut map = HashMap::new();
        let mut stack: Vec<Frame> = Vec::new();
        // the path the next node will take, and whether it is a mapping key
        for ev in Parser::new_from_str(text) {
            let Ok((ev, span)) = ev else { break };
            let pos = (span.start.line(), span.start.col() + 1);
            // where does a node starting here go?
            let node_path = |stack: &mut Vec<Frame>| -> Option<String> {
                match stack.last_mut() {
                    None => Some(String::new()),
                    Some(Frame::Seq { path, index }) => {
                        let p = format!("{path}[{index}]");
                        *index += 1;
                        Some(p)
                    }
                    Some(Frame::Map { path, key }) => key.take().map(|k| child(path, &k)),
                }
            };
            match ev {
                Event::Scalar(value, ..) => {
                    let is_key = matches!(stack.last(), Some(Frame::Map { key: None, .. }));
                    if is_key {
                        if let Some(Frame::Map { path, key }) = stack.last_mut() {
                            let p = child(path, &value);
                            map.insert(p, pos);
                            *key = Some(value.to_string());
                        }
                    } else if let Some(p) = node_path(&mut stack) {
                        map.entry(p.clone()).or_insert(pos);
                        map.insert(format!("{p}#value"), pos);
                    }
                }
                Event::MappingStart(..) => {
                    let p = node_path(&mut stack).unwrap_or_default();
                    map.entry(p.clone()).or_insert(pos);
                    map.insert(format!("{p}#value"), pos);
                    stack.push(Frame::Map { path: p, key: None });
                }
                Event::SequenceStart(..) => {
                    let p = node_path(&mut stack).unwrap_or_default();
                    map.entry(p.clone()).or_insert(pos);
                    map.insert(format!("{p}#value"), pos);
                    stack.push(Frame::Seq { path: p, index: 0 });
                }
                Event::MappingEnd | Event::SequenceEnd => {
                    stack.pop();
                }
                _ => {}
            }
        }
        Self { map }
    }

    /// Position of the node at `path`, or of its nearest ancestor that has one.
    pub fn find(&self, path: &str) -> Option<(usize, usize)> {
        let mut p = path.to_string();
        loop {
            if let Some(&pos) = self.map.get(&p) {
                return Some(pos);
            }
            let cut = p.rfind(['.', '['])?;
            p.truncate(cut);
        }
    }

    /// Position of the value at `path` (the key's position for mappings in block style).
    pub fn find_value(&self, path: &str) -> Option<(usize, usize)> {
        self.map.get(&format!("{path}#value")).copied().or_else(|| self.find(path))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nested_block_and_flow_paths() {
        let text = "name: x\ncase:\n  name: dam_break\naxes:\n  particles: [800, 1000]\n  dt:\n    - 0.1\n    - 0.2\n";
        let loc = Locations::index(text);
        assert_eq!(loc.find("name"), Some((1, 1)));
        assert_eq!(loc.find("case.name"), Some((3, 3)));
        assert_eq!(loc.find_value("case.name"), Some((3, 9)));
        assert_eq!(loc.find("axes.particles[1]"), Some((5, 20)));
        assert_eq!(loc.find("axes.dt[1]"), Some((8, 7)));
        // unknown deeper paths fall back to the nearest ancestor
        assert_eq!(loc.find("axes.dt[1].zz"), Some((8, 7)));
    }
}
