//! OpenDRIVE 1.4-1.7 XML to [`OpenDrive`], with `roxmltree`.
//!
//! Elements the map does not use (objects, signals, user data, surface, lateral profile, ...)
//! are skipped. Required attributes (a geometry's `s x y hdg length`, a road's `id` and
//! `length`, a lane's `id`, a section's `s`, an arc's `curvature`, a spiral's `curvStart` and
//! `curvEnd`) that are missing or not numbers are reported as [`MapError::Malformed`] with the
//! element's line and column. Polynomial coefficients that are absent count as 0 (several tools
//! omit zero terms); present but unparsable ones are errors.

use roxmltree::{Document, Node, ParsingOptions};

use crate::curve::{Geometry, GeometryKind, PRange};
use crate::error::MapError;
use crate::model::{
    Connection, ConnectionTarget, ContactPoint, Cubic, ElementType, Header, HeaderOffset, Junction,
    JunctionType, Lane, LaneSection, LaneType, OpenDrive, Road, RoadLink, RoadMark, RoadMarkColor,
    RoadMarkType, TrafficRule,
};

struct Ctx<'a, 'input> {
    doc: &'a Document<'input>,
}

impl<'input> Ctx<'_, 'input> {
    fn malformed(&self, node: Node<'_, 'input>, detail: String) -> MapError {
        let pos = self.doc.text_pos_at(node.range().start);
        MapError::Malformed {
            line: pos.row,
            column: pos.col,
            element: node.tag_name().name().to_owned(),
            detail,
        }
    }

    fn req_f64(&self, node: Node<'_, 'input>, name: &str) -> Result<f64, MapError> {
        match node.attribute(name) {
            None => Err(self.malformed(node, format!("missing required attribute {name}"))),
            Some(v) => self.num(node, name, v),
        }
    }

    fn opt_f64(&self, node: Node<'_, 'input>, name: &str) -> Result<Option<f64>, MapError> {
        node.attribute(name)
            .map(|v| self.num(node, name, v))
            .transpose()
    }

    fn num(&self, node: Node<'_, 'input>, name: &str, v: &str) -> Result<f64, MapError> {
        match v.trim().parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(self.malformed(
                node,
                format!("attribute {name}={v:?} is not a finite number"),
            )),
        }
    }

    fn int(&self, node: Node<'_, 'input>, name: &str) -> Result<i32, MapError> {
        let v = node
            .attribute(name)
            .ok_or_else(|| self.malformed(node, format!("missing required attribute {name}")))?;
        let t = v.trim();
        // Some tools write lane ids as "-1.0".
        t.parse::<i32>()
            .ok()
            .or_else(|| {
                t.parse::<f64>()
                    .ok()
                    .filter(|x| x.fract() == 0.0 && x.abs() < 1e6)
                    // Checked above: integral and small.
                    .map(|x| x as i32)
            })
            .ok_or_else(|| {
                self.malformed(node, format!("attribute {name}={v:?} is not an integer"))
            })
    }

    fn cubic(&self, node: Node<'_, 'input>, start: &str) -> Result<Cubic, MapError> {
        Ok(Cubic {
            start_m: self.req_f64(node, start)?,
            a: self.opt_f64(node, "a")?.unwrap_or(0.0),
            b: self.opt_f64(node, "b")?.unwrap_or(0.0),
            c: self.opt_f64(node, "c")?.unwrap_or(0.0),
            d: self.opt_f64(node, "d")?.unwrap_or(0.0),
        })
    }
}

fn elements<'a, 'input>(node: Node<'a, 'input>) -> impl Iterator<Item = Node<'a, 'input>> {
    node.children().filter(Node::is_element)
}

fn child<'a, 'input>(node: Node<'a, 'input>, name: &str) -> Option<Node<'a, 'input>> {
    elements(node).find(|n| n.tag_name().name() == name)
}

fn children_named<'a, 'input>(
    node: Node<'a, 'input>,
    name: &'static str,
) -> impl Iterator<Item = Node<'a, 'input>> {
    elements(node).filter(move |n| n.tag_name().name() == name)
}

fn sort_by_start(v: &mut [Cubic]) {
    v.sort_by(|a, b| a.start_m.total_cmp(&b.start_m));
}

fn contact(s: Option<&str>) -> Option<ContactPoint> {
    match s.map(str::trim) {
        Some("start") => Some(ContactPoint::Start),
        Some("end") => Some(ContactPoint::End),
        _ => None,
    }
}

/// Parses OpenDRIVE XML text.
///
/// # Errors
/// [`MapError::Xml`] for text that is not XML, [`MapError::NotOpenDrive`] for another root, and
/// [`MapError::Malformed`] (with line and column) for elements missing what the map needs.
///
/// An XML declaration that follows a comment (a licence header written before `<?xml ...?>`,
/// which XML forbids but libOpenDRIVE's pugixml and most tools accept) is read with a warning:
/// the declaration is blanked out (its bytes replaced by spaces, so every line and column
/// reported later stays that of the file) and the text parsed again.
pub fn parse_str(text: &str) -> Result<OpenDrive, MapError> {
    match parse_document(text) {
        Err(MapError::Xml {
            source: roxmltree::Error::UnexpectedDeclaration(pos),
        }) => {
            let Some(fixed) = blank_late_declaration(text, pos) else {
                return Err(MapError::Xml {
                    source: roxmltree::Error::UnexpectedDeclaration(pos),
                });
            };
            tracing::warn!(
                line = pos.row,
                column = pos.col,
                "the XML declaration follows a comment (not allowed by XML); read anyway"
            );
            parse_document(&fixed)
        }
        other => other,
    }
}

/// `text` with the XML declaration at `pos` replaced by spaces, when everything before it is
/// whitespace, a byte-order mark or comments; `None` otherwise.
fn blank_late_declaration(text: &str, pos: roxmltree::TextPos) -> Option<String> {
    let line_start: usize = text
        .split_inclusive('\n')
        .take(usize::try_from(pos.row).ok()?.checked_sub(1)?)
        .map(str::len)
        .sum();
    let col = usize::try_from(pos.col).ok()?.checked_sub(1)?;
    let start = line_start
        + text
            .get(line_start..)?
            .char_indices()
            .nth(col)
            .map(|(i, _)| i)?;
    if !text.get(start..)?.starts_with("<?xml") {
        return None;
    }
    // Only comments and whitespace may come before it.
    let mut prefix = text.get(..start)?.trim_start_matches('\u{feff}');
    loop {
        prefix = prefix.trim_start();
        if prefix.is_empty() {
            break;
        }
        let rest = prefix.strip_prefix("<!--")?;
        prefix = &rest[rest.find("-->")? + 3..];
    }
    let end = start + text.get(start..)?.find("?>")? + 2;
    let mut fixed = String::with_capacity(text.len());
    fixed.push_str(&text[..start]);
    fixed.extend(
        text[start..end]
            .chars()
            .map(|c| if c == '\n' || c == '\r' { c } else { ' ' }),
    );
    fixed.push_str(&text[end..]);
    Some(fixed)
}

/// Deepest element nesting accepted: OpenDRIVE itself nests about eight levels (`OpenDRIVE`,
/// `road`, `lanes`, `laneSection`, `left`, `lane`, `width`), `userData` a few more.
pub const MAX_XML_DEPTH: usize = 256;

/// Most elements accepted in one file (a large city map has about a million).
pub const MAX_XML_ELEMENTS: u64 = 20_000_000;

/// Most XML nodes (elements, text, attributes) roxmltree may build, after entity expansion.
const MAX_XML_NODES: u32 = 4 * 20_000_000;

/// Line and column (1-based) of byte `at` of `text`.
fn line_column(text: &str, at: usize) -> (u32, u32) {
    let before = &text.as_bytes()[..at.min(text.len())];
    let line = before.iter().filter(|&&b| b == b'\n').count() + 1;
    let col = before.len()
        - before
            .iter()
            .rposition(|&b| b == b'\n')
            .map_or(0, |i| i + 1)
        + 1;
    (
        u32::try_from(line).unwrap_or(u32::MAX),
        u32::try_from(col).unwrap_or(u32::MAX),
    )
}

/// A linear pass over the text before it is parsed: element nesting deeper than
/// [`MAX_XML_DEPTH`] or more than [`MAX_XML_ELEMENTS`] elements are refused (a 20 KB file
/// nested 5,000 levels deep overflowed the stack). Comments, CDATA, processing instructions,
/// the DTD and quoted attribute values are passed over; well-formedness is left to the parser.
fn check_bounds(text: &str, max_depth: usize, max_elements: u64) -> Result<(), MapError> {
    let b = text.as_bytes();
    let find = |from: usize, pat: &[u8]| -> usize {
        b.get(from..)
            .and_then(|rest| rest.windows(pat.len()).position(|w| w == pat))
            .map_or(b.len(), |i| from + i + pat.len())
    };
    let mut depth = 0usize;
    let mut elements = 0u64;
    let mut i = 0;
    while let Some(off) = b.get(i..).and_then(|r| r.iter().position(|&c| c == b'<')) {
        let at = i + off;
        let rest = &b[at..];
        if rest.starts_with(b"<!--") {
            i = find(at + 4, b"-->");
        } else if rest.starts_with(b"<![CDATA[") {
            i = find(at + 9, b"]]>");
        } else if rest.starts_with(b"<?") {
            i = find(at + 2, b"?>");
        } else if rest.starts_with(b"<!") {
            // DOCTYPE: up to the '>' outside its internal subset and quotes
            let (mut j, mut bracket, mut quote) = (at + 2, 0i32, None);
            while j < b.len() {
                match (quote, b[j]) {
                    (Some(q), c) if c == q => quote = None,
                    (None, c @ (b'"' | b'\'')) => quote = Some(c),
                    (None, b'[') => bracket += 1,
                    (None, b']') => bracket -= 1,
                    (None, b'>') if bracket <= 0 => break,
                    _ => {}
                }
                j += 1;
            }
            i = j + 1;
        } else if rest.starts_with(b"</") {
            depth = depth.saturating_sub(1);
            i = find(at + 2, b">");
        } else {
            // a start tag: up to its '>' outside quotes
            let (mut j, mut quote) = (at + 1, None);
            while j < b.len() {
                match (quote, b[j]) {
                    (Some(q), c) if c == q => quote = None,
                    (None, c @ (b'"' | b'\'')) => quote = Some(c),
                    (None, b'>') => break,
                    _ => {}
                }
                j += 1;
            }
            elements += 1;
            if elements > max_elements {
                return Err(MapError::TooManyElements {
                    limit: max_elements,
                });
            }
            if j < b.len() && j > at && b[j - 1] != b'/' {
                depth += 1;
                if depth > max_depth {
                    let (line, column) = line_column(text, at);
                    return Err(MapError::TooDeep {
                        line,
                        column,
                        limit: max_depth,
                    });
                }
            }
            i = j + 1;
        }
    }
    Ok(())
}

fn parse_document(text: &str) -> Result<OpenDrive, MapError> {
    check_bounds(text, MAX_XML_DEPTH, MAX_XML_ELEMENTS)?;
    let opts = ParsingOptions {
        allow_dtd: true,
        nodes_limit: MAX_XML_NODES,
    };
    let doc =
        Document::parse_with_options(text, opts).map_err(|source| MapError::Xml { source })?;
    let root = doc.root_element();
    if root.tag_name().name() != "OpenDRIVE" {
        return Err(MapError::NotOpenDrive {
            found: root.tag_name().name().to_owned(),
        });
    }
    let cx = Ctx { doc: &doc };
    let mut out = OpenDrive {
        header: Header::default(),
        roads: Vec::new(),
        junctions: Vec::new(),
    };
    for n in elements(root) {
        match n.tag_name().name() {
            "header" => out.header = parse_header(&cx, n)?,
            "road" => out.roads.push(parse_road(&cx, n)?),
            "junction" => out.junctions.push(parse_junction(&cx, n)?),
            other => tracing::trace!(element = other, "skipping top-level element"),
        }
    }
    Ok(out)
}

fn parse_header<'input>(cx: &Ctx<'_, 'input>, n: Node<'_, 'input>) -> Result<Header, MapError> {
    let rev = |name: &str| -> Result<u32, MapError> {
        match n.attribute(name) {
            None => Ok(0),
            Some(v) => v
                .trim()
                .parse::<u32>()
                .map_err(|_| cx.malformed(n, format!("attribute {name}={v:?} is not an integer"))),
        }
    };
    let geo_reference = child(n, "geoReference").and_then(|g| {
        let text: String = g
            .descendants()
            .filter(Node::is_text)
            .filter_map(|t| t.text())
            .collect();
        let t = text.trim();
        (!t.is_empty()).then(|| t.to_owned())
    });
    let offset = match child(n, "offset") {
        None => None,
        Some(o) => Some(HeaderOffset {
            x_m: cx.opt_f64(o, "x")?.unwrap_or(0.0),
            y_m: cx.opt_f64(o, "y")?.unwrap_or(0.0),
            z_m: cx.opt_f64(o, "z")?.unwrap_or(0.0),
            hdg_rad: cx.opt_f64(o, "hdg")?.unwrap_or(0.0),
        }),
    };
    Ok(Header {
        rev_major: rev("revMajor")?,
        rev_minor: rev("revMinor")?,
        name: n.attribute("name").unwrap_or_default().to_owned(),
        vendor: n.attribute("vendor").unwrap_or_default().to_owned(),
        geo_reference,
        offset,
    })
}

fn parse_road_link<'input>(
    cx: &Ctx<'_, 'input>,
    n: Node<'_, 'input>,
) -> Result<RoadLink, MapError> {
    let element_type = match n.attribute("elementType").map(str::trim) {
        Some("road") => ElementType::Road,
        Some("junction") => ElementType::Junction,
        other => {
            return Err(cx.malformed(
                n,
                format!("elementType {other:?} is neither \"road\" nor \"junction\""),
            ));
        }
    };
    let element_id = n
        .attribute("elementId")
        .ok_or_else(|| cx.malformed(n, "missing required attribute elementId".to_owned()))?
        .to_owned();
    Ok(RoadLink {
        element_type,
        element_id,
        contact_point: contact(n.attribute("contactPoint")),
    })
}

fn parse_road<'input>(cx: &Ctx<'_, 'input>, n: Node<'_, 'input>) -> Result<Road, MapError> {
    let id = n
        .attribute("id")
        .ok_or_else(|| cx.malformed(n, "missing required attribute id".to_owned()))?
        .to_owned();
    let length_m = cx.req_f64(n, "length")?;
    if length_m < 0.0 {
        return Err(cx.malformed(n, format!("negative road length {length_m}")));
    }
    let junction = n
        .attribute("junction")
        .map(str::trim)
        .filter(|j| *j != "-1" && !j.is_empty())
        .map(str::to_owned);
    let rule = match n.attribute("rule").map(str::trim) {
        Some("LHT" | "lht") => TrafficRule::LeftHand,
        _ => TrafficRule::RightHand,
    };
    let (mut predecessor, mut successor) = (None, None);
    if let Some(link) = child(n, "link") {
        if let Some(p) = child(link, "predecessor") {
            predecessor = Some(parse_road_link(cx, p)?);
        }
        if let Some(s) = child(link, "successor") {
            successor = Some(parse_road_link(cx, s)?);
        }
    }
    let mut plan_view = Vec::new();
    if let Some(pv) = child(n, "planView") {
        for g in children_named(pv, "geometry") {
            if let Some(geo) = parse_geometry(cx, g)? {
                plan_view.push(geo);
            }
        }
    }
    plan_view.sort_by(|a, b| a.s_m.total_cmp(&b.s_m));
    if plan_view.is_empty() {
        return Err(MapError::EmptyPlanView { road_id: id });
    }
    let mut elevation = Vec::new();
    if let Some(ep) = child(n, "elevationProfile") {
        for e in children_named(ep, "elevation") {
            elevation.push(cx.cubic(e, "s")?);
        }
    }
    sort_by_start(&mut elevation);
    let mut lane_offsets = Vec::new();
    let mut lane_sections = Vec::new();
    if let Some(lanes) = child(n, "lanes") {
        for lo in children_named(lanes, "laneOffset") {
            lane_offsets.push(cx.cubic(lo, "s")?);
        }
        for ls in children_named(lanes, "laneSection") {
            lane_sections.push(parse_section(cx, ls)?);
        }
    }
    sort_by_start(&mut lane_offsets);
    lane_sections.sort_by(|a, b| a.s_m.total_cmp(&b.s_m));
    let ends: Vec<f64> = lane_sections
        .iter()
        .skip(1)
        .map(|s| s.s_m)
        .chain(std::iter::once(length_m))
        .collect();
    for (sec, end) in lane_sections.iter_mut().zip(ends) {
        sec.s_end_m = end.max(sec.s_m);
    }
    Ok(Road {
        id,
        name: n.attribute("name").unwrap_or_default().to_owned(),
        length_m,
        junction,
        rule,
        predecessor,
        successor,
        plan_view,
        elevation,
        lane_offsets,
        lane_sections,
    })
}

fn parse_geometry<'input>(
    cx: &Ctx<'_, 'input>,
    g: Node<'_, 'input>,
) -> Result<Option<Geometry>, MapError> {
    let s = cx.req_f64(g, "s")?;
    let x = cx.req_f64(g, "x")?;
    let y = cx.req_f64(g, "y")?;
    let hdg = cx.req_f64(g, "hdg")?;
    let length = cx.req_f64(g, "length")?;
    if length < 0.0 {
        return Err(cx.malformed(g, format!("negative length {length}")));
    }
    let Some(k) = elements(g).next() else {
        return Err(cx.malformed(
            g,
            "geometry without a line/arc/spiral/poly3/paramPoly3".into(),
        ));
    };
    let kind = match k.tag_name().name() {
        "line" => GeometryKind::Line,
        "arc" => GeometryKind::Arc {
            curvature: cx.req_f64(k, "curvature")?,
        },
        "spiral" => GeometryKind::Spiral {
            curv_start: cx.req_f64(k, "curvStart")?,
            curv_end: cx.req_f64(k, "curvEnd")?,
            nodes: Vec::new(),
        },
        "poly3" => GeometryKind::Poly3 {
            a: cx.opt_f64(k, "a")?.unwrap_or(0.0),
            b: cx.opt_f64(k, "b")?.unwrap_or(0.0),
            c: cx.opt_f64(k, "c")?.unwrap_or(0.0),
            d: cx.opt_f64(k, "d")?.unwrap_or(0.0),
        },
        "paramPoly3" => {
            let mut u = [0.0; 4];
            let mut v = [0.0; 4];
            for (i, c) in ["a", "b", "c", "d"].iter().enumerate() {
                u[i] = cx.opt_f64(k, &format!("{c}U"))?.unwrap_or(0.0);
                v[i] = cx.opt_f64(k, &format!("{c}V"))?.unwrap_or(0.0);
            }
            let p_range = match k.attribute("pRange").map(str::trim) {
                Some("arcLength") => PRange::ArcLength,
                None | Some("normalized") => PRange::Normalized,
                Some(other) => {
                    return Err(cx.malformed(
                        k,
                        format!("pRange {other:?} is neither \"arcLength\" nor \"normalized\""),
                    ));
                }
            };
            GeometryKind::ParamPoly3 { u, v, p_range }
        }
        other => {
            tracing::warn!(element = other, "skipping unknown plan-view geometry");
            return Ok(None);
        }
    };
    Ok(Some(Geometry::new(s, x, y, hdg, length, kind)))
}

fn parse_section<'input>(
    cx: &Ctx<'_, 'input>,
    n: Node<'_, 'input>,
) -> Result<LaneSection, MapError> {
    let s_m = cx.req_f64(n, "s")?;
    let side = |name: &str| -> Result<Vec<Lane>, MapError> {
        let mut v = Vec::new();
        if let Some(sn) = child(n, name) {
            for l in children_named(sn, "lane") {
                v.push(parse_lane(cx, l)?);
            }
        }
        Ok(v)
    };
    let mut left = side("left")?;
    let mut right = side("right")?;
    let center = side("center")?.into_iter().next();
    left.sort_by_key(|l| l.id);
    right.sort_by_key(|l| -l.id);
    if let Some(bad) = left.iter().find(|l| l.id <= 0) {
        return Err(cx.malformed(n, format!("left lane with id {} (must be > 0)", bad.id)));
    }
    if let Some(bad) = right.iter().find(|l| l.id >= 0) {
        return Err(cx.malformed(n, format!("right lane with id {} (must be < 0)", bad.id)));
    }
    Ok(LaneSection {
        s_m,
        s_end_m: s_m,
        left,
        center,
        right,
    })
}

fn parse_lane<'input>(cx: &Ctx<'_, 'input>, n: Node<'_, 'input>) -> Result<Lane, MapError> {
    let id = cx.int(n, "id")?;
    let lane_type = LaneType::from_attr(n.attribute("type").unwrap_or("none"));
    let mut widths = Vec::new();
    for w in children_named(n, "width") {
        widths.push(cx.cubic(w, "sOffset")?);
    }
    sort_by_start(&mut widths);
    let mut road_marks = Vec::new();
    for m in children_named(n, "roadMark") {
        road_marks.push(RoadMark {
            s_offset_m: cx.req_f64(m, "sOffset")?,
            mark_type: RoadMarkType::from_attr(m.attribute("type").unwrap_or("none")),
            color: RoadMarkColor::from_attr(m.attribute("color").unwrap_or("standard")),
            width_m: cx.opt_f64(m, "width")?,
        });
    }
    road_marks.sort_by(|a, b| a.s_offset_m.total_cmp(&b.s_offset_m));
    let (mut predecessors, mut successors) = (Vec::new(), Vec::new());
    if let Some(link) = child(n, "link") {
        for p in children_named(link, "predecessor") {
            predecessors.push(cx.int(p, "id")?);
        }
        for s in children_named(link, "successor") {
            successors.push(cx.int(s, "id")?);
        }
    }
    Ok(Lane {
        id,
        lane_type,
        widths,
        road_marks,
        predecessors,
        successors,
    })
}

fn parse_junction<'input>(cx: &Ctx<'_, 'input>, n: Node<'_, 'input>) -> Result<Junction, MapError> {
    let id = n
        .attribute("id")
        .ok_or_else(|| cx.malformed(n, "missing required attribute id".to_owned()))?
        .to_owned();
    let mut connections = Vec::new();
    for c in children_named(n, "connection") {
        let attr = |name: &str| -> Result<String, MapError> {
            c.attribute(name)
                .map(str::to_owned)
                .ok_or_else(|| cx.malformed(c, format!("missing required attribute {name}")))
        };
        let mut lane_links = Vec::new();
        for l in children_named(c, "laneLink") {
            lane_links.push((cx.int(l, "from")?, cx.int(l, "to")?));
        }
        // OpenDRIVE 1.7 direct junctions name the road they lead into `linkedRoad`; default
        // junctions name a `connectingRoad` inside the junction. Either is accepted whatever the
        // junction's `type` says, since writers of 1.6 files used `connectingRoad` in junctions
        // that were direct in all but name.
        let target = match (c.attribute("connectingRoad"), c.attribute("linkedRoad")) {
            (Some(r), _) => ConnectionTarget::ConnectingRoad(r.to_owned()),
            (None, Some(r)) => ConnectionTarget::LinkedRoad(r.to_owned()),
            (None, None) => {
                return Err(cx.malformed(
                    c,
                    "missing required attribute connectingRoad (or linkedRoad in a direct junction)"
                        .to_owned(),
                ));
            }
        };
        connections.push(Connection {
            id: attr("id")?,
            incoming_road: attr("incomingRoad")?,
            target,
            contact_point: contact(c.attribute("contactPoint")),
            lane_links,
        });
    }
    Ok(Junction {
        id,
        name: n.attribute("name").unwrap_or_default().to_owned(),
        junction_type: JunctionType::from_attr(n.attribute("type")),
        connections,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn malformed_elements_report_their_position() {
        let text = "<OpenDRIVE>\n  <header revMajor=\"1\" revMinor=\"6\"/>\n  <road id=\"7\" length=\"10\">\n    <planView>\n      <geometry s=\"0\" x=\"0\" y=\"zero\" hdg=\"0\" length=\"10\"><line/></geometry>\n    </planView>\n  </road>\n</OpenDRIVE>\n";
        let e = parse_str(text).unwrap_err();
        match &e {
            MapError::Malformed {
                line,
                column,
                element,
                detail,
            } => {
                assert_eq!((*line, *column), (5, 7), "{e}");
                assert_eq!(element, "geometry");
                assert!(detail.contains("\"zero\""), "{detail}");
            }
            other => panic!("unexpected {other:?}"),
        }
        assert!(e.to_string().starts_with("5:7: <geometry>"), "{e}");
    }

    #[test]
    fn unknown_elements_are_skipped_and_root_is_checked() {
        let text = r#"<OpenDRIVE><header/><controller id="1"/><road id="1" length="5"><foo/>
            <planView><geometry s="0" x="0" y="0" hdg="0" length="5"><line/></geometry></planView>
            <objects><object id="x"/></objects></road></OpenDRIVE>"#;
        let d = parse_str(text).expect("parses");
        assert_eq!(d.roads.len(), 1);
        assert!(matches!(
            parse_str("<osm/>"),
            Err(MapError::NotOpenDrive { found }) if found == "osm"
        ));
        assert!(matches!(
            parse_str("<OpenDRIVE>"),
            Err(MapError::Xml { .. })
        ));
    }
}

#[cfg(test)]
mod bounds_tests {
    use super::{MapError, check_bounds};

    #[test]
    fn element_count_and_depth_are_counted_past_comments_cdata_dtd_and_quotes() {
        let text = "<?xml version=\"1.0\"?>\n<!DOCTYPE x [<!ENTITY e \"<a>\">]>\n\
            <r a=\"<b>\" b='>'><!-- <c><c> --><![CDATA[<d><d>]]><e/><e></e>\n<f><g/></f></r>";
        assert!(check_bounds(text, 2, 5).is_ok());
        assert!(matches!(
            check_bounds(text, 2, 4),
            Err(MapError::TooManyElements { limit: 4 })
        ));
        assert!(matches!(
            check_bounds(text, 1, 5),
            Err(MapError::TooDeep {
                line: 3,
                limit: 1,
                ..
            })
        ));
    }
}
