//! Every decoder of trajx-sensors on arbitrary bytes: none may panic. The first byte also
//! picks a header to splice in front, so the fuzzer reaches the record decoders and the
//! validation behind the length and header checks.
#![no_main]

use libfuzzer_sys::fuzz_target;
use trajx_core::{SensorId, Timestamp};
use trajx_sensors::{InvalidObjectPolicy, RadarDecoder, RadarFormat, ars408, ars548, generic};

fn with_header(data: &[u8]) -> Vec<u8> {
    let Some((&sel, rest)) = data.split_first() else {
        return Vec::new();
    };
    let (method, len): (u16, usize) = match sel % 5 {
        0 => (ars548::METHOD_OBJECT_LIST, ars548::OBJECT_LIST_LEN),
        1 => (ars548::METHOD_DETECTION_LIST, ars548::DETECTION_LIST_LEN),
        2 => (ars548::METHOD_SENSOR_STATUS, ars548::STATUS_LEN),
        3 => (ars548::METHOD_SENSOR_STATUS, ars548::LEGACY_STATUS_LEN),
        _ => return rest.to_vec(),
    };
    let mut out = vec![0u8; len];
    out[2..4].copy_from_slice(&method.to_be_bytes());
    out[4..8].copy_from_slice(&u32::try_from(len - 8).unwrap_or(0).to_be_bytes());
    let n = rest.len().min(len - 8);
    out[8..8 + n].copy_from_slice(&rest[..n]);
    if method == ars548::METHOD_OBJECT_LIST {
        out[50] %= 51;
    }
    out
}

fuzz_target!(|data: &[u8]| {
    for bytes in [data.to_vec(), with_header(data)] {
        let _ = ars548::decode(&bytes);
        let _ = ars408::decode_cannelloni(&bytes);
        let _ = generic::decode(&bytes);
        for format in [
            RadarFormat::Ars548,
            RadarFormat::Ars408Cannelloni { can_sensor_id: 0 },
            RadarFormat::Generic,
        ] {
            for policy in [
                InvalidObjectPolicy::RejectDatagram,
                InvalidObjectPolicy::SkipObject,
            ] {
                let mut d = RadarDecoder::new(format, SensorId(0)).with_policy(policy);
                let _ = d.push(&bytes, Timestamp::EPOCH);
            }
        }
    }
    if let Ok((_, frames)) = ars408::decode_cannelloni(data) {
        let mut asm = ars408::Ars408Assembler::new(0);
        for f in &frames {
            let _ = asm.push(f, Timestamp::EPOCH);
            let _ = ars408::decode_frame(f);
        }
    }
});
