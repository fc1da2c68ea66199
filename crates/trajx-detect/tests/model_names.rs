//! Class names from the model's own metadata (`names`, as Ultralytics exports write it) and the
//! file that overrides them, on the real FastestDet model with a `names` entry added.
//!
//! ONNX is protobuf: `metadata_props` is field 14 of `ModelProto`, a repeated
//! `StringStringEntryProto {key = 1, value = 2}`, so appending one encoded entry to the file
//! gives the same model with that metadata (what `onnx.helper.set_model_props` writes).

use std::path::{Path, PathBuf};

use trajx_core::support::shared_data;
use trajx_detect::{DetectError, Detector, DetectorConfig, parse_names_metadata};

fn data(rel: &str) -> PathBuf {
    shared_data(&format!("detector/FastestDet/{rel}")).expect("FastestDet shared data is required")
}

fn varint(mut n: usize, out: &mut Vec<u8>) {
    loop {
        let b = u8::try_from(n & 0x7f).expect("seven bits");
        n >>= 7;
        if n == 0 {
            out.push(b);
            return;
        }
        out.push(b | 0x80);
    }
}

fn field(tag: u8, bytes: &[u8], out: &mut Vec<u8>) {
    out.push(tag);
    varint(bytes.len(), out);
    out.extend_from_slice(bytes);
}

/// FastestDet.onnx with `metadata_props` entry `key = value` appended.
fn model_with_metadata(dir: &Path, key: &str, value: &str) -> PathBuf {
    let mut entry = Vec::new();
    field(0x0a, key.as_bytes(), &mut entry); // key = 1, length-delimited
    field(0x12, value.as_bytes(), &mut entry); // value = 2
    let mut model = std::fs::read(data("FastestDet.onnx")).expect("model");
    field(0x72, &entry, &mut model); // metadata_props = 14, length-delimited
    let path = dir.join("with-names.onnx");
    std::fs::write(&path, model).expect("write model");
    path
}

/// Ultralytics' form: `str(dict)` of index to name.
fn python_dict(names: &[String]) -> String {
    let items: Vec<String> = names
        .iter()
        .enumerate()
        .map(|(i, n)| format!("{i}: '{n}'"))
        .collect();
    format!("{{{}}}", items.join(", "))
}

fn coco() -> Vec<String> {
    trajx_detect::load_class_names(&data("coco.names")).expect("coco.names")
}

fn config(model: &Path, names: Option<PathBuf>) -> DetectorConfig {
    let mut c = DetectorConfig::fastestdet(model, Path::new("unused"));
    c.class_names_path = names;
    c.keep_classes = None;
    c.intra_op_threads = 1;
    c
}

#[test]
fn names_come_from_the_model_metadata() {
    let dir = tempfile::tempdir().expect("temp dir");
    let mut names = coco();
    names[0] = "pedestrian".into(); // differs from coco.names, so the source is visible
    let model = model_with_metadata(dir.path(), "names", &python_dict(&names));
    let det = Detector::new(config(&model, None)).expect("detector with metadata names");
    assert_eq!(det.class_names(), names.as_slice());
    // a names file overrides the metadata
    let det = Detector::new(config(&model, Some(data("coco.names")))).expect("with file");
    assert_eq!(det.class_names()[0], "person");
}

#[test]
fn a_model_without_names_asks_for_a_file() {
    let e = Detector::new(config(&data("FastestDet.onnx"), None)).expect_err("no names");
    assert!(matches!(e, DetectError::ClassNames { .. }), "{e}");
    assert!(e.to_string().contains("names"), "{e}");
    // metadata naming 79 classes for an 80-class output is the usual shape error
    let dir = tempfile::tempdir().expect("temp dir");
    let model = model_with_metadata(dir.path(), "names", &python_dict(&coco()[..79]));
    let e = Detector::new(config(&model, None)).expect_err("79 names");
    assert!(matches!(e, DetectError::OutputShape { .. }), "{e}");
}

#[test]
fn names_metadata_forms() {
    let got = parse_names_metadata("{0: 'person', 1: \"it's\", 2: 'traffic light'}");
    assert_eq!(
        got.as_deref(),
        Ok(&["person".to_string(), "it's".into(), "traffic light".into()][..])
    );
    let json = parse_names_metadata(r#"{"1": "b", "0": "a"}"#);
    assert_eq!(json.as_deref(), Ok(&["a".to_string(), "b".into()][..]));
    for bad in [
        "",
        "{}",
        "[0, 1]",
        "{0: 'a', 2: 'c'}",
        "{0: 'a', 0: 'b'}",
        "{x: 'a'}",
        "{0: a}",
    ] {
        assert!(parse_names_metadata(bad).is_err(), "{bad:?} parsed");
    }
}
