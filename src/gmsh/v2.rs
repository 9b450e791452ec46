//! Reader for MSH 2.2 files (also the identical 2.0/2.1 layouts), ASCII and binary.
//!
//! Sections read: `$PhysicalNames`, `$Nodes`, `$Elements`; all others are skipped.
//! * ASCII `$Nodes`: a count line, then `tag x y z` lines.
//! * ASCII `$Elements`: a count line, then `tag type ntags tag_1..tag_ntags node_1..node_k`
//!   lines; `tag_1` is the physical group (0 = none), `tag_2` the elementary entity.
//! * Binary `$Nodes`: the count as text, then per node a 4-byte int tag and three 8-byte
//!   floats.
//! * Binary `$Elements`: the count as text, then blocks, each a header of three 4-byte ints
//!   (type, count, ntags) followed by `count` records of `1 + ntags + k` 4-byte ints
//!   (tag, tags, nodes).
//!
//! gmsh writes an element once per physical group it belongs to; repeated triangles and
//! lines (same nodes) are read once, the first group listed winning.

use std::collections::{HashMap, HashSet};

use super::{
    element_node_count, element_type_name, for_each_section, line_group_name, parse_physical_names,
    parse_token, quote_found, Binary, Cursor, GmshError, Header, Location, PhysicalNames,
};
use crate::mesh::MeshSource;

/// Nodes read from `$Nodes`.
struct Nodes {
    coords: Vec<[f64; 3]>,
    index_of_tag: HashMap<u64, usize>,
}

/// Elements kept from `$Elements`.
struct Collector<'n> {
    file: &'n str,
    nodes: &'n Nodes,
    triangles: Vec<([usize; 3], u64)>,
    seen_triangles: HashSet<[usize; 3]>,
    /// segments with their physical-group number
    segments: Vec<([usize; 2], i64)>,
    seen_segments: HashSet<[usize; 2]>,
}

impl Collector<'_> {
    fn node(&self, at: Location, element: u64, tag: i64) -> Result<usize, GmshError> {
        let unknown = || GmshError::UnknownNode {
            file: self.file.to_string(),
            at,
            element,
            node: tag.max(0) as u64,
        };
        if tag <= 0 {
            return Err(unknown());
        }
        self.nodes
            .index_of_tag
            .get(&(tag as u64))
            .copied()
            .ok_or_else(unknown)
    }

    /// Keep or ignore one element; `physical` is 0 when the element is in no group.
    fn add(
        &mut self,
        at: Location,
        element: u64,
        element_type: i64,
        physical: i64,
        node_tags: &[i64],
    ) -> Result<(), GmshError> {
        match element_type {
            15 => Ok(()),
            1 | 2 => {
                let expected = if element_type == 1 { 2 } else { 3 };
                if node_tags.len() != expected {
                    return Err(GmshError::Malformed {
                        file: self.file.to_string(),
                        at,
                        expected: format!(
                            "{expected} node tags for element {element} ({})",
                            element_type_name(element_type)
                        ),
                        found: format!("{} node tags", node_tags.len()),
                    });
                }
                if element_type == 2 {
                    let t = [
                        self.node(at, element, node_tags[0])?,
                        self.node(at, element, node_tags[1])?,
                        self.node(at, element, node_tags[2])?,
                    ];
                    let mut key = t;
                    key.sort_unstable();
                    if self.seen_triangles.insert(key) {
                        self.triangles.push((t, element));
                    }
                } else if physical != 0 {
                    let s = [
                        self.node(at, element, node_tags[0])?,
                        self.node(at, element, node_tags[1])?,
                    ];
                    let key = [s[0].min(s[1]), s[0].max(s[1])];
                    if self.seen_segments.insert(key) {
                        self.segments.push((s, physical));
                    }
                }
                Ok(())
            }
            _ => Err(GmshError::UnsupportedElement {
                file: self.file.to_string(),
                at,
                element,
                element_type,
                name: element_type_name(element_type),
            }),
        }
    }
}

/// Parse the sections after `$MeshFormat`.
pub(super) fn parse(name: &str, header: &Header, mut cur: Cursor) -> Result<MeshSource, GmshError> {
    let bin = Binary {
        little_endian: header.little_endian,
    };
    let mut names = PhysicalNames::new();
    let mut nodes: Option<Nodes> = None;
    let mut kept: Option<(Vec<([usize; 3], u64)>, Vec<([usize; 2], i64)>)> = None;
    for_each_section(&mut cur, |section, cur| match section {
        "PhysicalNames" => {
            names.extend(parse_physical_names(cur)?);
            Ok(true)
        }
        "Nodes" => {
            if nodes.is_some() {
                return Err(cur.malformed(cur.at(), "a single $Nodes section", "a second one"));
            }
            nodes = Some(if header.binary {
                nodes_binary(cur, bin)?
            } else {
                nodes_ascii(cur)?
            });
            cur.expect_end("$EndNodes")?;
            Ok(true)
        }
        "Elements" => {
            let Some(nodes) = nodes.as_ref() else {
                return Err(cur.malformed(
                    cur.at(),
                    "the $Nodes section before $Elements",
                    "$Elements first",
                ));
            };
            if kept.is_some() {
                return Err(cur.malformed(cur.at(), "a single $Elements section", "a second one"));
            }
            let mut col = Collector {
                file: name,
                nodes,
                triangles: Vec::new(),
                seen_triangles: HashSet::new(),
                segments: Vec::new(),
                seen_segments: HashSet::new(),
            };
            if header.binary {
                elements_binary(cur, bin, &mut col)?;
            } else {
                elements_ascii(cur, &mut col)?;
            }
            cur.expect_end("$EndElements")?;
            kept = Some((col.triangles, col.segments));
            Ok(true)
        }
        _ => Ok(false),
    })?;
    let (triangles, segments) = kept.unwrap_or_default();
    let segments = segments
        .into_iter()
        .map(|(s, group)| (s, line_group_name(&names, group)))
        .collect();
    let coords = nodes.map(|n| n.coords).unwrap_or_default();
    Ok(MeshSource::new(name, coords, triangles, segments))
}

fn count_line(cur: &mut Cursor, what: &str) -> Result<usize, GmshError> {
    let (at, line) = cur.text_line(what)?;
    parse_token(line.split_ascii_whitespace().next(), cur.file, at, what)
}

fn insert_node(
    cur: &Cursor,
    nodes: &mut Nodes,
    at: Location,
    tag: i64,
    p: [f64; 3],
) -> Result<(), GmshError> {
    if tag <= 0 {
        return Err(cur.malformed(at, "a positive node tag", &tag.to_string()));
    }
    if !(p[0].is_finite() && p[1].is_finite() && p[2].is_finite()) {
        return Err(cur.malformed(
            at,
            &format!("finite coordinates for node {tag}"),
            &format!("{p:?}"),
        ));
    }
    let index = nodes.coords.len();
    if nodes.index_of_tag.insert(tag as u64, index).is_some() {
        return Err(cur.malformed(at, "unique node tags", &format!("node {tag} a second time")));
    }
    nodes.coords.push(p);
    Ok(())
}

fn nodes_ascii(cur: &mut Cursor) -> Result<Nodes, GmshError> {
    let n = count_line(cur, "the number of nodes")?;
    let mut nodes = Nodes {
        coords: Vec::with_capacity(n.min(1 << 20)),
        index_of_tag: HashMap::with_capacity(n.min(1 << 20)),
    };
    let what = "a node line `tag x y z`";
    for _ in 0..n {
        let (at, line) = cur.text_line(what)?;
        let mut t = line.split_ascii_whitespace();
        let tag: i64 = parse_token(t.next(), cur.file, at, what)?;
        let x: f64 = parse_token(t.next(), cur.file, at, what)?;
        let y: f64 = parse_token(t.next(), cur.file, at, what)?;
        let z: f64 = parse_token(t.next(), cur.file, at, what)?;
        insert_node(cur, &mut nodes, at, tag, [x, y, z])?;
    }
    Ok(nodes)
}

fn nodes_binary(cur: &mut Cursor, bin: Binary) -> Result<Nodes, GmshError> {
    let n = count_line(cur, "the number of nodes")?;
    let cap = n.min((cur.bytes.len() - cur.pos) / 28);
    let mut nodes = Nodes {
        coords: Vec::with_capacity(cap),
        index_of_tag: HashMap::with_capacity(cap),
    };
    for i in 0..n {
        let at = cur.at();
        let rec = cur.take(
            28,
            &format!(
                "node {} of {n} (4-byte tag and three 8-byte coordinates)",
                i + 1
            ),
        )?;
        let tag = bin.i32(&rec[0..4]) as i64;
        let p = [
            bin.f64(&rec[4..12]),
            bin.f64(&rec[12..20]),
            bin.f64(&rec[20..28]),
        ];
        insert_node(cur, &mut nodes, at, tag, p)?;
    }
    Ok(nodes)
}

fn elements_ascii(cur: &mut Cursor, col: &mut Collector) -> Result<(), GmshError> {
    let n = count_line(cur, "the number of elements")?;
    let what = "an element line `tag type ntags tags... nodes...`";
    let mut node_tags = Vec::new();
    for _ in 0..n {
        let (at, line) = cur.text_line(what)?;
        if line.trim_start().starts_with('$') {
            return Err(cur.malformed(
                at,
                &format!("{n} element lines"),
                &quote_found(line.as_bytes()),
            ));
        }
        let mut t = line.split_ascii_whitespace();
        let tag: u64 = parse_token(t.next(), cur.file, at, "an element tag")?;
        let ty: i64 = parse_token(t.next(), cur.file, at, "an element type")?;
        let ntags: usize = parse_token(t.next(), cur.file, at, "the number of element tags")?;
        let mut physical = 0i64;
        for k in 0..ntags {
            let v: i64 = parse_token(t.next(), cur.file, at, &format!("{ntags} element tags"))?;
            if k == 0 {
                physical = v;
            }
        }
        node_tags.clear();
        for tok in t {
            node_tags.push(parse_token::<i64>(Some(tok), cur.file, at, "a node tag")?);
        }
        col.add(at, tag, ty, physical, &node_tags)?;
    }
    Ok(())
}

fn elements_binary(cur: &mut Cursor, bin: Binary, col: &mut Collector) -> Result<(), GmshError> {
    let n = count_line(cur, "the number of elements")?;
    let mut read = 0usize;
    let mut ints: Vec<i64> = Vec::new();
    while read < n {
        let at = cur.at();
        let head = cur.take(12, "an element-block header (type, count, ntags)")?;
        let (ty, count, ntags) = (
            bin.i32(&head[0..4]),
            bin.i32(&head[4..8]),
            bin.i32(&head[8..12]),
        );
        if count <= 0 || count as usize > n - read || ntags < 0 {
            return Err(cur.malformed(
                at,
                &format!(
                    "an element-block header (type, count ≤ {}, ntags ≥ 0)",
                    n - read
                ),
                &format!("type {ty}, count {count}, ntags {ntags}"),
            ));
        }
        let ty = ty as i64;
        let nn = match (ty, element_node_count(ty)) {
            (1 | 2 | 15, Some(nn)) => nn,
            _ => {
                let at = cur.at();
                let element = cur
                    .take(4, "an element tag")
                    .map(|b| bin.i32(b).max(0) as u64)?;
                return Err(GmshError::UnsupportedElement {
                    file: cur.file.to_string(),
                    at,
                    element,
                    element_type: ty,
                    name: element_type_name(ty),
                });
            }
        };
        let ints_per = 1 + ntags as usize + nn;
        for k in 0..count as usize {
            let at = cur.at();
            let rec = cur.take(
                4 * ints_per,
                &format!(
                    "element {} of {n} ({}, {ints_per} 4-byte integers)",
                    read + k + 1,
                    element_type_name(ty)
                ),
            )?;
            ints.clear();
            ints.extend(rec.chunks_exact(4).map(|b| bin.i32(b) as i64));
            let tag = ints[0];
            if tag <= 0 {
                return Err(cur.malformed(at, "a positive element tag", &tag.to_string()));
            }
            let physical = if ntags > 0 { ints[1] } else { 0 };
            col.add(at, tag as u64, ty, physical, &ints[1 + ntags as usize..])?;
        }
        read += count as usize;
    }
    Ok(())
}
