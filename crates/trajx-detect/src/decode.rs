//! Output decoders: raw model outputs to scored, classed boxes in model-input pixels.
//!
//! The decoders are plain functions on `(shape, data)` views, independent of ONNX Runtime, so
//! they can be checked on hand-made tensors. Every decoder validates the shapes first and returns
//! [`DetectError::OutputShape`] when the model does not fit the chosen format.

use crate::config::OutputFormat;
use crate::error::DetectError;
use wide::f32x8;

/// A view of one float output tensor.
#[derive(Debug, Clone, Copy)]
pub struct OutputTensor<'a> {
    /// Dimensions as ONNX Runtime reports them.
    pub shape: &'a [i64],
    /// Row-major data, `shape.iter().product()` values.
    pub data: &'a [f32],
}

/// One decoded box before NMS, in model-input pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Candidate {
    /// Corners `[x_min, y_min, x_max, y_max]`, model-input pixels.
    pub box_px: [f64; 4],
    /// Confidence in `[0, 1]`.
    pub score: f64,
    /// Index into the model's class list.
    pub class_id: usize,
}

/// What the decoders need besides the tensors.
#[derive(Debug, Clone, Copy)]
pub struct DecodeParams<'a> {
    /// Number of classes of the model (length of its class-name list).
    pub num_classes: usize,
    /// Model input `[width, height]`, pixels.
    pub input_size_px: [usize; 2],
    /// Candidates scoring at or below this are skipped.
    pub score_threshold: f64,
    /// Per class: keep it? (length `num_classes`). The best class of a box is chosen among all
    /// classes first, then filtered, as Ultralytics' `classes=` does.
    pub keep_class: &'a [bool],
}

/// `score > threshold`, false for NaN.
fn passes(score: f64, threshold: f64) -> bool {
    score > threshold
}

fn sigmoid(x: f64) -> f64 {
    1.0 / (1.0 + (-x).exp())
}

fn shape_error(
    format: OutputFormat,
    outputs: &[OutputTensor<'_>],
    expected: String,
) -> DetectError {
    DetectError::OutputShape {
        format,
        shapes: outputs.iter().map(|o| o.shape.to_vec()).collect(),
        expected,
    }
}

/// Dimensions as `usize`, or `None` when one is negative or the data length disagrees.
fn dims(t: &OutputTensor<'_>) -> Option<Vec<usize>> {
    let d: Option<Vec<usize>> = t.shape.iter().map(|&v| usize::try_from(v).ok()).collect();
    let d = d?;
    (d.iter().product::<usize>() == t.data.len()).then_some(d)
}

/// Index and value of the largest of `n` values read by `get` (first wins on ties, NaN never).
fn argmax(n: usize, get: impl Fn(usize) -> f32) -> (usize, f32) {
    let mut best = (0, f32::NEG_INFINITY);
    for i in 0..n {
        let v = get(i);
        if v > best.1 {
            best = (i, v);
        }
    }
    best
}

/// Decodes the outputs of a model of `format`, appending candidates to `out`.
///
/// # Errors
/// [`DetectError::OutputShape`] when the outputs do not have the format's layout for
/// `params.num_classes` classes.
pub fn decode(
    format: OutputFormat,
    outputs: &[OutputTensor<'_>],
    params: &DecodeParams<'_>,
    out: &mut Vec<Candidate>,
) -> Result<(), DetectError> {
    match format {
        OutputFormat::FastestDet => decode_fastestdet(outputs, params, out),
        OutputFormat::Yolov8 => decode_ultralytics(format, outputs, params, false, out),
        OutputFormat::Yolov5 => decode_ultralytics(format, outputs, params, true, out),
        OutputFormat::Darknet => decode_darknet(outputs, params, out),
    }
}

/// Best score and class for each of `plane` cells, eight cells to a vector (read with [`lane`]),
/// from class planes laid out one after the other: the same as a per-cell [`argmax`] (the first
/// of equal scores wins, NaN never).
fn best_classes(classes: &[f32], plane: usize) -> (Vec<f32x8>, Vec<f32x8>) {
    let lanes = plane.div_ceil(8);
    let mut score = vec![f32x8::splat(f32::NEG_INFINITY); lanes];
    let mut class = vec![f32x8::ZERO; lanes];
    for (k, class_plane) in classes.chunks_exact(plane).enumerate() {
        let k = f32x8::splat(k as f32);
        let (body, tail) = class_plane.as_chunks::<8>();
        let values = body.iter().map(|c| f32x8::new(*c));
        let last = (!tail.is_empty()).then(|| {
            let mut c = [f32::NEG_INFINITY; 8];
            c[..tail.len()].copy_from_slice(tail);
            f32x8::new(c)
        });
        for ((v, s), c) in values.chain(last).zip(&mut score).zip(&mut class) {
            // `v > s` is false for NaN.
            let better = v.simd_gt(*s);
            *s = better.bitselect(v, *s);
            *c = better.bitselect(k, *c);
        }
    }
    (score, class)
}

/// Value `i` of values stored eight to a vector.
fn lane(v: &[f32x8], i: usize) -> f32 {
    v.get(i / 8).map_or(f32::NAN, |x| x.as_array()[i % 8])
}

fn decode_fastestdet(
    outputs: &[OutputTensor<'_>],
    p: &DecodeParams<'_>,
    out: &mut Vec<Candidate>,
) -> Result<(), DetectError> {
    let format = OutputFormat::FastestDet;
    let channels = 5 + p.num_classes;
    let expected = || {
        format!(
            "one output [1, {channels}, H, W] (5 + {} classes)",
            p.num_classes
        )
    };
    let [t] = outputs else {
        return Err(shape_error(format, outputs, expected()));
    };
    let d = dims(t).ok_or_else(|| shape_error(format, outputs, expected()))?;
    let [1, c, gh, gw] = d[..] else {
        return Err(shape_error(format, outputs, expected()));
    };
    if c != channels || gh == 0 || gw == 0 {
        return Err(shape_error(format, outputs, expected()));
    }
    let plane = gh * gw;
    let at = |ch: usize, cell: usize| f64::from(t.data[ch * plane + cell]);
    let [in_w, in_h] = [p.input_size_px[0] as f64, p.input_size_px[1] as f64];
    // Best class of every cell, class by class over the contiguous class planes (the same
    // result as a per-cell argmax: the first of equal scores wins, NaN never).
    let (best_score, best_class) = best_classes(&t.data[5 * plane..], plane);
    // The score is a weighted geometric mean of objectness and class score, never above the
    // larger of the two: cells where both are clearly below the threshold skip the powers.
    let below = p.score_threshold * (1.0 - 1e-9);
    for row in 0..gh {
        for col in 0..gw {
            let cell = row * gw + col;
            let obj = at(0, cell);
            // Class indices below 2^24 are exact in f32.
            let (cls, cls_score) = (lane(&best_class, cell) as usize, lane(&best_score, cell));
            if obj.max(f64::from(cls_score)) < below {
                continue;
            }
            let score = obj.powf(0.6) * f64::from(cls_score).powf(0.4);
            if !passes(score, p.score_threshold) || !p.keep_class[cls] {
                continue;
            }
            let cx = (col as f64 + at(1, cell).tanh()) / gw as f64;
            let cy = (row as f64 + at(2, cell).tanh()) / gh as f64;
            let w = sigmoid(at(3, cell));
            let h = sigmoid(at(4, cell));
            out.push(Candidate {
                box_px: [
                    (cx - 0.5 * w) * in_w,
                    (cy - 0.5 * h) * in_h,
                    (cx + 0.5 * w) * in_w,
                    (cy + 0.5 * h) * in_h,
                ],
                score,
                class_id: cls,
            });
        }
    }
    Ok(())
}

fn decode_ultralytics(
    format: OutputFormat,
    outputs: &[OutputTensor<'_>],
    p: &DecodeParams<'_>,
    objectness: bool,
    out: &mut Vec<Candidate>,
) -> Result<(), DetectError> {
    let head = if objectness { 5 } else { 4 };
    let channels = head + p.num_classes;
    let expected = || {
        format!(
            "one output [1, {channels}, N] or [1, N, {channels}] ({head} + {} classes)",
            p.num_classes
        )
    };
    let [t] = outputs else {
        return Err(shape_error(format, outputs, expected()));
    };
    let d = dims(t).ok_or_else(|| shape_error(format, outputs, expected()))?;
    let [1, a, b] = d[..] else {
        return Err(shape_error(format, outputs, expected()));
    };
    // The exporter's own order wins when both axes fit: YOLOv8 writes channels first, YOLOv5
    // anchors first.
    let channels_first = match (a == channels, b == channels) {
        (true, true) => !objectness,
        (true, false) => true,
        (false, true) => false,
        (false, false) => return Err(shape_error(format, outputs, expected())),
    };
    let n = if channels_first { b } else { a };
    let get = |anchor: usize, ch: usize| {
        if channels_first {
            t.data[ch * n + anchor]
        } else {
            t.data[anchor * channels + ch]
        }
    };
    for i in 0..n {
        let obj = if objectness {
            f64::from(get(i, 4))
        } else {
            1.0
        };
        if objectness && !passes(obj, p.score_threshold) {
            continue;
        }
        let (cls, cls_score) = argmax(p.num_classes, |k| get(i, head + k));
        let score = obj * f64::from(cls_score);
        if !passes(score, p.score_threshold) || !p.keep_class[cls] {
            continue;
        }
        let (cx, cy) = (f64::from(get(i, 0)), f64::from(get(i, 1)));
        let (w, h) = (f64::from(get(i, 2)), f64::from(get(i, 3)));
        out.push(Candidate {
            box_px: [cx - w / 2.0, cy - h / 2.0, cx + w / 2.0, cy + h / 2.0],
            score,
            class_id: cls,
        });
    }
    Ok(())
}

fn decode_darknet(
    outputs: &[OutputTensor<'_>],
    p: &DecodeParams<'_>,
    out: &mut Vec<Candidate>,
) -> Result<(), DetectError> {
    let format = OutputFormat::Darknet;
    let nc = p.num_classes;
    let expected =
        || format!("two outputs, boxes [1, N, 1, 4] or [1, N, 4] and scores [1, N, {nc}]");
    let [o0, o1] = outputs else {
        return Err(shape_error(format, outputs, expected()));
    };
    let d0 = dims(o0).ok_or_else(|| shape_error(format, outputs, expected()))?;
    let d1 = dims(o1).ok_or_else(|| shape_error(format, outputs, expected()))?;
    let is_boxes = |d: &[usize]| matches!(d, [1, _, 1, 4] | [1, _, 4]);
    let is_scores = |d: &[usize]| matches!(d, [1, _, k] if *k == nc);
    let (boxes, bd, scores, sd) = if is_boxes(&d0) && is_scores(&d1) {
        (o0, d0, o1, d1)
    } else if is_boxes(&d1) && is_scores(&d0) {
        (o1, d1, o0, d0)
    } else {
        return Err(shape_error(format, outputs, expected()));
    };
    let n = bd[1];
    if sd[1] != n {
        return Err(shape_error(format, outputs, expected()));
    }
    let [in_w, in_h] = [p.input_size_px[0] as f64, p.input_size_px[1] as f64];
    for i in 0..n {
        let (cls, s) = argmax(nc, |k| scores.data[i * nc + k]);
        let score = f64::from(s);
        if !passes(score, p.score_threshold) || !p.keep_class[cls] {
            continue;
        }
        let b = &boxes.data[i * 4..i * 4 + 4];
        out.push(Candidate {
            box_px: [
                f64::from(b[0]) * in_w,
                f64::from(b[1]) * in_h,
                f64::from(b[2]) * in_w,
                f64::from(b[3]) * in_h,
            ],
            score,
            class_id: cls,
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(nc: usize, keep: &[bool]) -> DecodeParams<'_> {
        DecodeParams {
            num_classes: nc,
            input_size_px: [640, 640],
            score_threshold: 0.25,
            keep_class: keep,
        }
    }

    /// Two anchors, 3 classes: anchor 0 is class 2 at 0.9, anchor 1 is below threshold.
    fn yolov8_rows() -> Vec<[f32; 7]> {
        vec![
            [100.0, 200.0, 40.0, 20.0, 0.1, 0.0, 0.9],
            [300.0, 300.0, 10.0, 10.0, 0.2, 0.1, 0.0],
        ]
    }

    /// The class-major, eight-cell argmax equals the per-cell one, ties (first wins) and NaN
    /// included, for a plane that is not a multiple of eight cells.
    #[test]
    fn best_classes_equals_the_per_cell_argmax() {
        let (plane, classes) = (53, 11);
        let data: Vec<f32> = (0..plane * classes)
            .map(|i| match i % 17 {
                0 => f32::NAN,
                3 | 4 => 0.5,
                _ => ((i * 7919) % 101) as f32 / 100.0,
            })
            .collect();
        let (score, class) = best_classes(&data, plane);
        for cell in 0..plane {
            let (k, v) = argmax(classes, |k| data[k * plane + cell]);
            let found = (lane(&class, cell) as usize, lane(&score, cell).to_bits());
            assert_eq!(found, (k, v.to_bits()));
        }
    }

    #[test]
    fn yolov8_reads_both_axis_orders() {
        let rows = yolov8_rows();
        let keep = [true; 3];
        let last: Vec<f32> = rows.iter().flatten().copied().collect();
        let mut first = vec![0.0f32; 14];
        for (a, r) in rows.iter().enumerate() {
            for (c, v) in r.iter().enumerate() {
                first[c * 2 + a] = *v;
            }
        }
        for (shape, data) in [(vec![1i64, 7, 2], &first), (vec![1, 2, 7], &last)] {
            let mut out = Vec::new();
            let t = OutputTensor {
                shape: &shape,
                data,
            };
            decode(OutputFormat::Yolov8, &[t], &params(3, &keep), &mut out).unwrap();
            assert_eq!(out.len(), 1, "{shape:?}");
            assert_eq!(out[0].class_id, 2);
            assert!((out[0].score - 0.9).abs() < 1e-6);
            assert_eq!(out[0].box_px, [80.0, 190.0, 120.0, 210.0]);
        }
    }

    #[test]
    fn yolov5_multiplies_objectness() {
        let data = [10.0f32, 10.0, 4.0, 4.0, 0.5, 0.8, 0.1];
        let shape = [1i64, 1, 7];
        let keep = [true; 2];
        let mut out = Vec::new();
        let t = OutputTensor {
            shape: &shape,
            data: &data,
        };
        decode(OutputFormat::Yolov5, &[t], &params(2, &keep), &mut out).unwrap();
        assert_eq!(out.len(), 1);
        assert!((out[0].score - 0.4).abs() < 1e-6);
        assert_eq!(out[0].class_id, 0);
    }

    #[test]
    fn class_filter_drops_after_argmax() {
        let rows = yolov8_rows();
        let last: Vec<f32> = rows.iter().flatten().copied().collect();
        let shape = [1i64, 2, 7];
        let keep = [true, true, false];
        let mut out = Vec::new();
        let t = OutputTensor {
            shape: &shape,
            data: &last,
        };
        decode(OutputFormat::Yolov8, &[t], &params(3, &keep), &mut out).unwrap();
        assert!(out.is_empty());
    }

    #[test]
    fn darknet_finds_boxes_and_scores_in_either_order() {
        let boxes = [0.1f32, 0.2, 0.3, 0.4];
        let scores = [0.1f32, 0.7, 0.0];
        let bs = [1i64, 1, 1, 4];
        let ss = [1i64, 1, 3];
        let keep = [true; 3];
        let b = OutputTensor {
            shape: &bs,
            data: &boxes,
        };
        let s = OutputTensor {
            shape: &ss,
            data: &scores,
        };
        for outs in [[b, s], [s, b]] {
            let mut out = Vec::new();
            decode(OutputFormat::Darknet, &outs, &params(3, &keep), &mut out).unwrap();
            assert_eq!(out.len(), 1);
            assert_eq!(out[0].class_id, 1);
            let want = [64.0, 128.0, 192.0, 256.0];
            for (g, w) in out[0].box_px.iter().zip(want) {
                assert!((g - w).abs() < 1e-3);
            }
        }
    }

    #[test]
    fn wrong_shapes_are_typed_errors() {
        let keep = [true; 80];
        let data = vec![0.0f32; 85 * 4];
        let shape = [1i64, 85, 2, 2];
        let t = OutputTensor {
            shape: &shape,
            data: &data,
        };
        // A FastestDet map fed to the YOLOv8 decoder, and a FastestDet decoder with the wrong
        // class count.
        for (format, nc) in [(OutputFormat::Yolov8, 80), (OutputFormat::FastestDet, 79)] {
            let e = decode(format, &[t], &params(nc, &keep[..nc]), &mut Vec::new()).unwrap_err();
            assert!(
                matches!(&e, DetectError::OutputShape { shapes, .. } if shapes == &[shape.to_vec()]),
                "{e}"
            );
        }
        // Data shorter than the shape says.
        let short = OutputTensor {
            shape: &shape,
            data: &data[..10],
        };
        assert!(
            decode(
                OutputFormat::FastestDet,
                &[short],
                &params(80, &keep),
                &mut Vec::new()
            )
            .is_err()
        );
        assert!(
            decode(
                OutputFormat::Darknet,
                &[t],
                &params(80, &keep),
                &mut Vec::new()
            )
            .is_err()
        );
    }
}
