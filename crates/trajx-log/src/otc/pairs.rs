//! Point pairs pixel -> road / UTM: OTVision's `.otrfpts` (JSON) or CSV rows `u_px,v_px,x,y`.

use std::path::Path;

use super::OtcError;

/// Source (pixel) and destination (road / UTM) points of a pair file, in the file's order.
pub type PointLists = (Vec<[f64; 2]>, Vec<[f64; 2]>);

/// Reads a point pair file: OTVision `.otrfpts` (a JSON object of points
/// `{"1": {"x_px", "y_px", "x_utm" | "lon_utm", "y_utm" | "lat_utm"}, ...}`), or CSV rows
/// `u_px,v_px,x,y` (a header line, blank lines and `#` comments allowed).
///
/// # Errors
/// [`OtcError::Io`] when the file cannot be read, [`OtcError::Json`] when an `.otrfpts` file is
/// not JSON, [`OtcError::Field`] for a point without its coordinates, [`OtcError::Line`] for a
/// CSV row that is not four finite numbers.
pub fn read_point_pairs(path: &Path) -> Result<PointLists, OtcError> {
    let text = std::fs::read_to_string(path).map_err(|source| OtcError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    if path.extension().is_some_and(|e| e == "otrfpts") {
        otrfpts(path, &text)
    } else {
        csv(path, &text)
    }
}

fn otrfpts(path: &Path, text: &str) -> Result<PointLists, OtcError> {
    let v: serde_json::Value = serde_json::from_str(text).map_err(|source| OtcError::Json {
        path: path.to_path_buf(),
        bz2: false,
        source,
    })?;
    let obj = v.as_object().ok_or_else(|| OtcError::Field {
        path: path.to_path_buf(),
        field: "(root)".into(),
        detail: "an .otrfpts file is a JSON object of points".into(),
    })?;
    let (mut src, mut dst) = (Vec::new(), Vec::new());
    for (k, p) in obj {
        let num = |names: &[&str]| -> Result<f64, OtcError> {
            names
                .iter()
                .find_map(|n| p.get(*n).and_then(serde_json::Value::as_f64))
                .ok_or_else(|| OtcError::Field {
                    path: path.to_path_buf(),
                    field: format!("point {k}"),
                    detail: format!("missing {}", names.join("/")),
                })
        };
        src.push([num(&["x_px"])?, num(&["y_px"])?]);
        dst.push([num(&["x_utm", "lon_utm"])?, num(&["y_utm", "lat_utm"])?]);
    }
    Ok((src, dst))
}

fn csv(path: &Path, text: &str) -> Result<PointLists, OtcError> {
    let (mut src, mut dst) = (Vec::new(), Vec::new());
    for (n, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let bad = |detail: String| OtcError::Line {
            path: path.to_path_buf(),
            line: n + 1,
            detail,
        };
        let v: Result<Vec<f64>, _> = line.split(',').map(|s| s.trim().parse::<f64>()).collect();
        match v {
            Ok(v) if v.len() >= 4 && v[..4].iter().any(|x| !x.is_finite()) => {
                return Err(bad(format!(
                    "every coordinate must be finite, got `{line}`"
                )));
            }
            Ok(v) if v.len() >= 4 => {
                src.push([v[0], v[1]]);
                dst.push([v[2], v[3]]);
            }
            _ if n == 0 => {}
            _ => return Err(bad(format!("expected `u_px,v_px,x,y`, got `{line}`"))),
        }
    }
    Ok((src, dst))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_rows_and_otrfpts_points() {
        let dir = tempfile::tempdir().expect("temporary folder");
        let p = dir.path().join("pairs.csv");
        std::fs::write(&p, "u_px,v_px,x,y\n1,2,3,4\n# note\n5,6,7,8\n").expect("write");
        let (src, dst) = read_point_pairs(&p).expect("CSV pairs");
        assert_eq!(src, vec![[1.0, 2.0], [5.0, 6.0]]);
        assert_eq!(dst, vec![[3.0, 4.0], [7.0, 8.0]]);
        std::fs::write(&p, "1,2,3,4\n1,2,inf,4\n").expect("write");
        let e = read_point_pairs(&p)
            .expect_err("infinite coordinate")
            .to_string();
        assert!(
            e.contains("pairs.csv:2: every coordinate must be finite"),
            "{e}"
        );

        let p = dir.path().join("site.otrfpts");
        std::fs::write(
            &p,
            r#"{"1": {"x_px": 1.0, "y_px": 2.0, "lon_utm": 3.0, "lat_utm": 4.0}}"#,
        )
        .expect("write");
        assert_eq!(
            read_point_pairs(&p).expect("otrfpts"),
            (vec![[1.0, 2.0]], vec![[3.0, 4.0]])
        );
    }
}
