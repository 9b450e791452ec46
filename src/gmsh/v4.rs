//! Reader for MSH 4.1 files (ASCII and binary), through the `mshio` crate.
//!
//! `mshio` parses `$Entities`, `$Nodes` and `$Elements` and skips everything else, so
//! `$PhysicalNames` (text even in binary files) is read here first by walking the sections.
//! Physical groups of lines come from the `$Entities` curves: a line element belongs to the
//! curve its block is attached to, and the curve lists its physical tags.
//!
//! Node numbering: when the node tags are dense (max − min + 1 = number of nodes) `mshio`
//! drops them (`node_tags` is `None`) and assumes that node `tag` is at index `tag − min`
//! of the nodes in file order. That holds for files written by gmsh, but not for a file
//! whose dense tags are permuted across blocks, so the tags are re-read from the raw
//! `$Nodes` section (`node_tags_in_file_order`) and mapped explicitly unless they are in
//! order.

use std::collections::HashMap;
use std::panic::{catch_unwind, AssertUnwindSafe};

use mshio::ElementType;

use super::{
    element_type_name, ends_complete, for_each_section, line_group_name, parse_physical_names,
    Cursor, GmshError, Header, Location, PhysicalNames,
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

/// The node tags of the `$Nodes` section whose body starts at byte `body`, in file order.
///
/// `mshio` drops the tags when they are dense (max − min + 1 = count), assuming that the
/// nodes are stored in tag order. That holds for gmsh's own files but not after e.g. a
/// renumbering that permutes the tags, so the tags are read here again (layout of MSH 4.1:
/// `numEntityBlocks numNodes minTag maxTag`, then per block `entityDim entityTag parametric
/// numNodesInBlock`, the block's tags, then its coordinates; binary ints are 4 bytes and
/// size_t's 8 bytes). `None` if the section does not have that layout.
fn node_tags_in_file_order(bytes: &[u8], body: usize, header: &Header) -> Option<Vec<u64>> {
    let data = bytes.get(body..)?;
    let mut tags = Vec::new();
    if header.binary {
        let le = header.little_endian;
        let mut pos = 0usize;
        let mut take = |n: usize| -> Option<&[u8]> {
            let s = data.get(pos..pos.checked_add(n)?)?;
            pos += n;
            Some(s)
        };
        let size_t = |b: &[u8]| -> u64 {
            let a: [u8; 8] = [b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]];
            if le {
                u64::from_le_bytes(a)
            } else {
                u64::from_be_bytes(a)
            }
        };
        let int = |b: &[u8]| -> i32 {
            let a: [u8; 4] = [b[0], b[1], b[2], b[3]];
            if le {
                i32::from_le_bytes(a)
            } else {
                i32::from_be_bytes(a)
            }
        };
        let head = take(32)?;
        let blocks = size_t(&head[0..8]);
        let total = size_t(&head[8..16]);
        tags.reserve(usize::try_from(total).ok()?.min(data.len() / 32));
        for _ in 0..blocks {
            let b = take(20)?;
            if int(&b[8..12]) != 0 {
                return None; // parametric nodes
            }
            let n = usize::try_from(size_t(&b[12..20])).ok()?;
            let t = take(n.checked_mul(8)?)?;
            tags.extend(t.chunks_exact(8).map(size_t));
            take(n.checked_mul(24)?)?;
        }
    } else {
        let mut toks = data
            .split(|b| b.is_ascii_whitespace())
            .filter(|t| !t.is_empty());
        let int = |toks: &mut dyn Iterator<Item = &[u8]>| -> Option<i64> {
            std::str::from_utf8(toks.next()?).ok()?.parse().ok()
        };
        let blocks = int(&mut toks)?;
        let total = int(&mut toks)?;
        let (_min, _max) = (int(&mut toks)?, int(&mut toks)?);
        tags.reserve(usize::try_from(total).ok()?.min(data.len() / 8));
        for _ in 0..blocks {
            let (_dim, _entity) = (int(&mut toks)?, int(&mut toks)?);
            let (parametric, n) = (int(&mut toks)?, int(&mut toks)?);
            if parametric != 0 || n < 0 {
                return None;
            }
            for _ in 0..n {
                tags.push(u64::try_from(int(&mut toks)?).ok()?);
            }
            for _ in 0..n.checked_mul(3)? {
                toks.next()?;
            }
        }
    }
    Some(tags)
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
    let mut nodes_body = None;
    let scan = for_each_section(&mut cur, |section, cur| {
        if section == "Nodes" && nodes_body.is_none() {
            nodes_body = Some(cur.pos);
            Ok(false)
        } else if section == "PhysicalNames" {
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
            return Err(if ends_complete(bytes) {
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

    // Nodes: coordinates from mshio, tags re-read from the file (see `node_tags_in_file_order`).
    let mut coords: Vec<[f64; 3]> = Vec::new();
    let index = match (&msh.data.nodes, nodes_body) {
        (None, _) => NodeIndex::Sparse(HashMap::new()),
        (Some(_), None) => {
            return Err(malformed(
                "a `$Nodes` line".into(),
                "none while scanning the sections".into(),
            ))
        }
        (Some(nodes), Some(body)) => {
            for block in &nodes.node_blocks {
                coords.extend(block.nodes.iter().map(|p| [p.x, p.y, p.z]));
            }
            let at = if header.binary {
                Location::Byte(body)
            } else {
                Location::Line(1 + bytes[..body].iter().filter(|&&b| b == b'\n').count())
            };
            let tags = node_tags_in_file_order(bytes, body, header)
                .filter(|t| t.len() == coords.len())
                .ok_or_else(|| GmshError::Malformed {
                    file: name.to_string(),
                    at,
                    expected: format!("{} node tags in the $Nodes section", coords.len()),
                    found: "a section that could not be re-read".into(),
                })?;
            let min_tag = tags.first().copied().unwrap_or(1);
            let in_order = tags
                .iter()
                .enumerate()
                .all(|(i, &t)| t.checked_sub(min_tag) == Some(i as u64));
            if in_order {
                NodeIndex::Dense {
                    min_tag,
                    n: tags.len(),
                }
            } else {
                let mut map = HashMap::with_capacity(tags.len());
                for (i, &t) in tags.iter().enumerate() {
                    if map.insert(t, i).is_some() {
                        return Err(GmshError::Malformed {
                            file: name.to_string(),
                            at,
                            expected: "unique node tags in the $Nodes section".into(),
                            found: format!("node {t} twice"),
                        });
                    }
                }
                NodeIndex::Sparse(map)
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
