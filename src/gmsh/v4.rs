//! Reader for MSH 4.1 files (ASCII and binary), through the `mshio` crate.
//!
//! `mshio` parses `$Entities`, `$Nodes` and `$Elements` and skips everything else, so
//! `$PhysicalNames` (text even in binary files) is read here first by walking the sections.
//! Physical groups of lines come from the `$Entities` curves: a line element belongs to the
//! curve its block is attached to, and the curve lists its physical tags.
//!
//! Node numbering: when the node tags are dense (max − min + 1 = number of nodes) `mshio`
//! drops them (`node_tags` is `None`) and node `tag` is at index `tag − min_tag` of the
//! nodes concatenated in file order — which holds for files written by gmsh, which stores
//! nodes in tag order. With sparse tags the per-block tag maps are used.

use std::collections::HashMap;
use std::panic::{catch_unwind, AssertUnwindSafe};

use mshio::ElementType;

use super::{
    element_type_name, for_each_section, line_group_name, parse_physical_names, Cursor, GmshError,
    Header, Location, PhysicalNames,
};
use crate::mesh::MeshSource;

/// Map from node tag to 0-based index.
enum NodeIndex {
    /// Tags `min_tag..min_tag + n` in file order.
    Dense { min_tag: u64, n: usize },
    /// Explicit map.
    Sparse(HashMap<u64, usize>),
}

impl NodeIndex {
    fn get(&self, tag: u64) -> Option<usize> {
        match self {
            NodeIndex::Dense { min_tag, n } => {
                let i = tag.checked_sub(*min_tag)?;
                (i < *n as u64).then_some(i as usize)
            }
            NodeIndex::Sparse(map) => map.get(&tag).copied(),
        }
    }
}

/// Where `mshio` stopped and why.
struct ParseFailure {
    offset: Option<usize>,
    context: String,
    problem: String,
}

/// Byte offset of the sub-slice `part` inside `whole`, if it is one.
fn offset_in(whole: &[u8], part: &[u8]) -> Option<usize> {
    let (w, p) = (whole.as_ptr() as usize, part.as_ptr() as usize);
    (p >= w && p <= w + whole.len()).then(|| p - w)
}

fn describe(bytes: &[u8], err: &mshio::MshParserError<&[u8]>) -> ParseFailure {
    let offset = err.backtrace.first().and_then(|(s, _)| offset_in(bytes, s));
    let msh_errors = err.filtered_backtrace();
    // backtrace: innermost first; contexts read best outermost first
    let contexts: Vec<&str> = msh_errors
        .iter()
        .rev()
        .filter_map(|(_, k)| k.context())
        .collect();
    let problem = msh_errors
        .iter()
        .find(|(_, k)| k.context().is_none())
        .map(|(_, k)| k.to_string());
    let (context, problem) = match (problem, contexts.split_last()) {
        (Some(p), _) => (contexts.join(" > "), p),
        (None, Some((inner, outer))) => (outer.join(" > "), inner.to_string()),
        (None, None) => (
            String::new(),
            "the data does not follow the MSH 4.1 format".into(),
        ),
    };
    let context = if context.is_empty() {
        "the file".to_string()
    } else {
        context
    };
    ParseFailure {
        offset,
        context,
        problem,
    }
}

/// Does the file end with a `$End...` line (i.e. is it plausibly complete)?
fn ends_with_end_tag(bytes: &[u8]) -> bool {
    let body = bytes.trim_ascii_end();
    let last_line = match body.iter().rposition(|&b| b == b'\n') {
        Some(i) => &body[i + 1..],
        None => body,
    };
    last_line.trim_ascii_start().starts_with(b"$End")
}

/// Parse an MSH 4.1 file; `cur` is after `$EndMeshFormat`.
pub(super) fn parse(
    bytes: &[u8],
    name: &str,
    header: &Header,
    mut cur: Cursor,
) -> Result<MeshSource, GmshError> {
    // $PhysicalNames: walk the sections; a failure to skip some other section is left for
    // mshio to report precisely.
    let mut names = PhysicalNames::new();
    let mut names_failed = false;
    let scan = for_each_section(&mut cur, |section, cur| {
        if section == "PhysicalNames" {
            let parsed = parse_physical_names(cur).inspect_err(|_| names_failed = true)?;
            names.extend(parsed);
            Ok(true)
        } else {
            Ok(false)
        }
    });
    if let Err(e) = scan {
        if names_failed {
            return Err(e);
        }
    }

    let parsed = catch_unwind(AssertUnwindSafe(|| {
        mshio::parse_msh_bytes(bytes).map_err(|e| describe(bytes, &e))
    }));
    let msh = match parsed {
        Err(_) => {
            return Err(GmshError::ParserPanic {
                file: name.to_string(),
            })
        }
        Ok(Err(fail)) => {
            let at = match fail.offset {
                None => Location::NotTracked,
                Some(o) if header.binary => Location::Byte(o),
                Some(o) => Location::Line(1 + bytes[..o].iter().filter(|&&b| b == b'\n').count()),
            };
            return Err(if ends_with_end_tag(bytes) {
                GmshError::Msh41 {
                    file: name.to_string(),
                    at,
                    context: fail.context,
                    problem: fail.problem,
                }
            } else {
                GmshError::Truncated {
                    file: name.to_string(),
                    at,
                    expected: format!("more data in {} ({})", fail.context, fail.problem),
                }
            });
        }
        Ok(Ok(msh)) => msh,
    };
    let malformed = |expected: String, found: String| GmshError::Malformed {
        file: name.to_string(),
        at: Location::NotTracked,
        expected,
        found,
    };

    // Nodes.
    let mut coords: Vec<[f64; 3]> = Vec::new();
    let index = match &msh.data.nodes {
        None => NodeIndex::Sparse(HashMap::new()),
        Some(nodes) => {
            let total: usize = nodes.node_blocks.iter().map(|b| b.nodes.len()).sum();
            coords.reserve(total);
            let sparse = nodes.node_blocks.iter().any(|b| b.node_tags.is_some());
            let mut map = HashMap::new();
            for block in &nodes.node_blocks {
                let offset = coords.len();
                coords.extend(block.nodes.iter().map(|p| [p.x, p.y, p.z]));
                if sparse {
                    let Some(tags) = &block.node_tags else {
                        return Err(malformed(
                            format!(
                                "node tags for the nodes of entity ({}, {})",
                                block.entity_dim, block.entity_tag
                            ),
                            "a block without tags among sparse ones".into(),
                        ));
                    };
                    for (&tag, &local) in tags {
                        map.insert(tag, offset + local);
                    }
                }
            }
            if sparse {
                NodeIndex::Sparse(map)
            } else {
                let span = (nodes.max_node_tag - nodes.min_node_tag).saturating_add(1);
                if span != total as u64 {
                    return Err(malformed(
                        format!("{total} distinct node tags"),
                        format!(
                            "tags {}..={} ({span} values) in the $Nodes header",
                            nodes.min_node_tag, nodes.max_node_tag
                        ),
                    ));
                }
                NodeIndex::Dense {
                    min_tag: nodes.min_node_tag,
                    n: total,
                }
            }
        }
    };

    // Physical group of each curve.
    let mut curve_group: HashMap<i32, i64> = HashMap::new();
    if let Some(entities) = &msh.data.entities {
        for curve in &entities.curves {
            if let Some(&p) = curve.physical_tags.first() {
                curve_group.insert(curve.tag, (p as i64).abs());
            }
        }
    }

    // Elements.
    let mut triangles = Vec::new();
    let mut segments = Vec::new();
    let node = |element: u64, tag: u64| {
        index.get(tag).ok_or_else(|| GmshError::UnknownNode {
            file: name.to_string(),
            at: Location::NotTracked,
            element,
            node: tag,
        })
    };
    if let Some(elements) = &msh.data.elements {
        for block in &elements.element_blocks {
            let expected_nodes = match block.element_type {
                ElementType::Pnt => continue,
                ElementType::Lin2 => 2,
                ElementType::Tri3 => 3,
                other => {
                    let ty = other as i64;
                    return Err(GmshError::UnsupportedElement {
                        file: name.to_string(),
                        at: Location::NotTracked,
                        element: block.elements.first().map_or(0, |e| e.element_tag),
                        element_type: ty,
                        name: element_type_name(ty),
                    });
                }
            };
            let group = if expected_nodes == 2 {
                match curve_group.get(&block.entity_tag) {
                    Some(&g) if block.entity_dim == 1 => Some(line_group_name(&names, g)),
                    _ => continue, // lines in no physical group are ignored
                }
            } else {
                None
            };
            for el in &block.elements {
                if el.nodes.len() != expected_nodes {
                    return Err(malformed(
                        format!(
                            "{expected_nodes} nodes for element {} ({})",
                            el.element_tag,
                            element_type_name(block.element_type as i64)
                        ),
                        format!("{} nodes", el.nodes.len()),
                    ));
                }
                let t = el.element_tag;
                match &group {
                    None => triangles.push((
                        [
                            node(t, el.nodes[0])?,
                            node(t, el.nodes[1])?,
                            node(t, el.nodes[2])?,
                        ],
                        t,
                    )),
                    Some(g) => {
                        segments.push(([node(t, el.nodes[0])?, node(t, el.nodes[1])?], g.clone()))
                    }
                }
            }
        }
    }
    Ok(MeshSource::new(name, coords, triangles, segments))
}
