//! `trajx-rs sim`: the simulator as a tool: write a site configuration for a scenario, stream a
//! scenario's sensors to a running daemon over UDP (ARS548 datagrams and detection frames), and
//! record a scenario to files (`sim record`: one MCAP as the daemon records it plus the ground
//! truth, the dGPS logs as NMEA and CSV).

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::path::Path;

use anyhow::{Context, Result};
use trajx_core::SensorId;
use trajx_sim::{Scenario, Simulation};

use crate::daemon::Ready;
use crate::demo::{demo_config, setup_pose, simulate_raw, stream_scene, write_dgps_runs};

fn load(scenario: &Path) -> Result<Scenario> {
    let mut s = Scenario::load(scenario)
        .with_context(|| format!("cannot load scenario {}", scenario.display()))?;
    s.radar.output = trajx_sim::RadarOutput::Both;
    Ok(s)
}

/// Writes the site configuration of a scenario (sensors on loopback, port 0).
pub fn write_config(scenario: &Path, out: &Path, mcap_dir: &Path) -> Result<()> {
    let sim = Simulation::new(&load(scenario)?)?;
    let cfg = demo_config(sim.site(), mcap_dir);
    std::fs::write(out, toml::to_string(&cfg)?)
        .with_context(|| format!("cannot write {}", out.display()))?;
    println!("wrote {}", out.display());
    Ok(())
}

/// Streams a scenario to the addresses in a daemon's ready file; writes the ground truth.
pub async fn stream(
    scenario: &Path,
    ready_file: &Path,
    speed: f64,
    truth: Option<&Path>,
) -> Result<()> {
    let text = std::fs::read_to_string(ready_file)
        .with_context(|| format!("cannot read the ready file {}", ready_file.display()))?;
    let v: serde_json::Value = serde_json::from_str(&text).context("ready file is not JSON")?;
    let parse = |key: &str| -> Result<Vec<(SensorId, SocketAddr)>> {
        let map: BTreeMap<String, String> = serde_json::from_value(v[key].clone())
            .with_context(|| format!("ready file: `{key}`"))?;
        map.into_iter()
            .map(|(id, a)| Ok((SensorId(id.parse()?), a.parse()?)))
            .collect()
    };
    let ready = Ready {
        radars: parse("radars")?,
        cameras: parse("cameras")?,
    };
    let mut sim = Simulation::new(&load(scenario)?)?;
    let s = stream_scene(&mut sim, &ready, speed).await?;
    println!(
        "streamed {:.1} simulated seconds in {:.1} s: {} radar datagrams, {} camera frames",
        s.sim_secs, s.wall_secs, s.radar_datagrams, s.camera_frames
    );
    if let Some(path) = truth {
        trajx_sim::output::write_ground_truth_json(path, sim.ground_truth())?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

/// What `sim record` wrote.
#[derive(Debug)]
pub struct Recorded {
    /// The MCAP file.
    pub mcap: std::path::PathBuf,
    /// Raw camera frames and radar object lists in it.
    pub raw_records: usize,
    /// Vehicles on its ground-truth channel.
    pub vehicles: usize,
    /// The dGPS NMEA files, one per test-vehicle run (each with a CSV twin).
    pub dgps_nmea: Vec<std::path::PathBuf>,
    /// Trajectories of the tracker run (with `--track`).
    pub trajectories: Option<usize>,
}

/// `trajx-rs sim record`: runs a scenario to its end and writes into `out`:
///
/// - `<name>.mcap` (the scenario's name): the raw measurement channels (`/camera/detections`, `/radar/objects` as
///   decoded from the simulated ARS548 datagrams, as `demo --offline` feeds them), the site
///   configuration in the metadata (so `trajx-rs replay` runs on it without `--config`), the
///   Foxglove channels trajx-log writes, and the ground truth of every vehicle on
///   [`trajx_sim::output::GROUND_TRUTH_TOPIC`]. With `track`, also the tracker's `/tracks` and
///   `/trajectories` from the same pipeline the daemon runs, so the file is what the daemon
///   would have recorded.
/// - `dgps_run<k>.nmea` / `.csv` per test-vehicle run, `ground_truth.json` / `.csv`,
///   `site.toml` (the site configuration), `site.json` (the simulator's site description) and
///   `setup_pose.json` (for `trajx-rs eval table --pose`).
pub fn record(scenario: &Path, out: &Path, track: bool) -> Result<Recorded> {
    let scenario = load(scenario)?;
    let mut sim = Simulation::new(&scenario).context("cannot start the simulator")?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let partial = out.join(".partial");
    if partial.exists() {
        std::fs::remove_dir_all(&partial)
            .with_context(|| format!("cannot clear {}", partial.display()))?;
    }
    let site = sim.site().clone();
    let cfg = demo_config(&site, out);
    let (mut raw, dgps) = simulate_raw(&mut sim)?;
    raw.sort_by_key(|r| (r.t(), r.sensor()));
    let raw_records = raw.len();

    let mut log_cfg = crate::site::log_config(&cfg, &partial, "sim");
    log_cfg.max_file_bytes = None;
    log_cfg.max_file_duration_secs = None;
    let writer = trajx_log::LogWriter::spawn(log_cfg).context("cannot start the MCAP writer")?;
    let sender = writer.sender();
    let trajectories = if track {
        let t = crate::replay::run_offline(
            &cfg,
            trajx_track::SensorMode::Fused,
            raw,
            Some(&sender),
            || {},
        )?;
        Some(t.len())
    } else {
        for r in raw {
            let rec = match r {
                trajx_core::RawRecord::Camera(f) => trajx_log::LogRecord::Detections(f),
                trajx_core::RawRecord::Radar(f) => trajx_log::LogRecord::Radar(f),
            };
            // offline: wait for room instead of dropping
            sender
                .send(rec, None)
                .map_err(|e| anyhow::anyhow!("log writer: {e}"))?;
        }
        None
    };
    drop(sender);
    let summary = writer.finish().context("cannot finish the MCAP file")?;
    let [file] = summary.files.as_slice() else {
        anyhow::bail!(
            "the writer produced {} files, expected one (rotation is off)",
            summary.files.len()
        );
    };
    // the scenario's name as a file name (anything but letters, digits, `-` and `_` becomes `_`)
    let stem: String = scenario
        .name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    let mcap = out.join(format!("{stem}.mcap"));
    add_ground_truth(&file.path, &mcap, sim.ground_truth())?;
    std::fs::remove_dir_all(&partial)
        .with_context(|| format!("cannot remove {}", partial.display()))?;

    let dgps_nmea = write_dgps_runs(out, &dgps)?.into_values().collect();
    trajx_sim::output::write_ground_truth_json(&out.join("ground_truth.json"), sim.ground_truth())?;
    trajx_sim::output::write_ground_truth_csv(&out.join("ground_truth.csv"), sim.ground_truth())?;
    trajx_sim::output::write_site_json(&out.join("site.json"), &site)?;
    std::fs::write(out.join("site.toml"), toml::to_string(&cfg)?)
        .with_context(|| format!("cannot write {}", out.join("site.toml").display()))?;
    std::fs::write(
        out.join("setup_pose.json"),
        serde_json::to_string_pretty(&setup_pose(&site))?,
    )?;
    Ok(Recorded {
        mcap,
        raw_records,
        vehicles: sim.ground_truth().len(),
        dgps_nmea,
        trajectories,
    })
}

/// Copies the MCAP file `src` to `dst` record by record (schemas, channels, messages, metadata
/// and attachments keep their ids and bytes) and adds one message per vehicle of `truth` on
/// [`trajx_sim::output::GROUND_TRUTH_TOPIC`], interleaved by log time. trajx-log has no channel
/// for the simulator's truth, so it is added here rather than in the writer.
pub fn add_ground_truth(src: &Path, dst: &Path, truth: &[trajx_sim::VehicleTruth]) -> Result<()> {
    use mcap::records::{MessageHeader, Record};

    let bytes = std::fs::read(src).with_context(|| format!("cannot read {}", src.display()))?;
    let file =
        std::fs::File::create(dst).with_context(|| format!("cannot create {}", dst.display()))?;
    let mcap_err = |what: &'static str| {
        move |e: mcap::McapError| anyhow::anyhow!("{}: {what}: {e}", dst.display())
    };
    let mut profile = String::new();
    let records = mcap::read::ChunkFlattener::new(&bytes)
        .with_context(|| format!("{} is not an MCAP file", src.display()))?;
    // The ground truth, in log-time order: (log time, JSON).
    let mut gt: Vec<(u64, Vec<u8>)> = Vec::with_capacity(truth.len());
    for v in truth {
        let Some(last) = v.samples.last() else {
            continue;
        };
        let t = u64::try_from(last.t.as_nanos()).unwrap_or(0);
        gt.push((t, serde_json::to_vec(v)?));
    }
    gt.sort_by_key(|g| g.0);
    let mut gt = gt.into_iter().peekable();
    let mut writer: Option<mcap::Writer<std::io::BufWriter<std::fs::File>>> = None;
    let mut file = Some(file);
    let mut gt_channel: Option<u16> = None;
    // the new channel and schema take ids after every one the file uses
    let summary = mcap::Summary::read(&bytes)
        .map_err(|e| anyhow::anyhow!("{}: summary: {e}", src.display()))?
        .with_context(|| format!("{} has no summary section", src.display()))?;
    let max_channel = summary.channels.keys().copied().max().unwrap_or(0);
    let max_schema = summary.schemas.keys().copied().max().unwrap_or(0);
    let mut seq = 0u32;
    let open = |profile: &str, file: std::fs::File| {
        mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .profile(profile)
            .create(std::io::BufWriter::new(file))
    };
    for rec in records {
        let rec = rec.with_context(|| format!("a record of {}", src.display()))?;
        if let Record::Header(h) = &rec {
            profile.clone_from(&h.profile);
            continue;
        }
        if writer.is_none() {
            let f = file.take().context("MCAP output already opened")?;
            writer = Some(open(&profile, f).map_err(mcap_err("open"))?);
        }
        let Some(w) = writer.as_mut() else { continue };
        match rec {
            Record::Schema { header, data } => {
                w.add_schema_with_id(header.id, &header.name, &header.encoding, &data)
                    .map_err(mcap_err("schema"))?;
            }
            Record::Channel(c) => {
                w.add_channel_with_id(
                    c.id,
                    c.schema_id,
                    &c.topic,
                    &c.message_encoding,
                    &c.metadata,
                )
                .map_err(mcap_err("channel"))?;
            }
            Record::Message { header, data } => {
                while let Some((t, _)) = gt.peek()
                    && *t <= header.log_time
                {
                    let Some((t, json)) = gt.next() else { break };
                    let ch = ground_truth_channel(w, &mut gt_channel, max_schema, max_channel)?;
                    w.write_to_known_channel(
                        &MessageHeader {
                            channel_id: ch,
                            sequence: seq,
                            log_time: t,
                            publish_time: t,
                        },
                        &json,
                    )
                    .map_err(mcap_err("ground truth message"))?;
                    seq += 1;
                }
                w.write_to_known_channel(&header, &data)
                    .map_err(mcap_err("message"))?;
            }
            Record::Metadata(m) => w.write_metadata(&m).map_err(mcap_err("metadata"))?,
            Record::Attachment { header, data, .. } => w
                .attach(&mcap::Attachment {
                    log_time: header.log_time,
                    create_time: header.create_time,
                    name: header.name,
                    media_type: header.media_type,
                    data,
                })
                .map_err(mcap_err("attachment"))?,
            // the data section ends here; the summary is rebuilt by the writer
            Record::DataEnd(_) => break,
            _ => {}
        }
    }
    let Some(mut w) = writer else {
        anyhow::bail!("{} holds no records", src.display());
    };
    for (t, json) in gt {
        let ch = ground_truth_channel(&mut w, &mut gt_channel, max_schema, max_channel)?;
        w.write_to_known_channel(
            &MessageHeader {
                channel_id: ch,
                sequence: seq,
                log_time: t,
                publish_time: t,
            },
            &json,
        )
        .map_err(mcap_err("ground truth message"))?;
        seq += 1;
    }
    if gt_channel.is_none() {
        ground_truth_channel(&mut w, &mut gt_channel, max_schema, max_channel)?;
    }
    w.finish().map_err(mcap_err("finish"))?;
    Ok(())
}

/// The ground-truth channel's id, adding its schema and channel on first use (after every id
/// the copied file used).
fn ground_truth_channel<W: std::io::Write + std::io::Seek>(
    w: &mut mcap::Writer<W>,
    channel: &mut Option<u16>,
    max_schema: u16,
    max_channel: u16,
) -> Result<u16> {
    if let Some(c) = *channel {
        return Ok(c);
    }
    let schema = serde_json::to_vec(&trajx_sim::output::vehicle_truth_json_schema())?;
    let sid = w
        .add_schema_with_id(
            max_schema + 1,
            trajx_sim::output::GROUND_TRUTH_SCHEMA_NAME,
            "jsonschema",
            &schema,
        )
        .map_err(|e| anyhow::anyhow!("ground truth schema: {e}"))?;
    let cid = w
        .add_channel_with_id(
            max_channel + 1,
            sid,
            trajx_sim::output::GROUND_TRUTH_TOPIC,
            "json",
            &BTreeMap::new(),
        )
        .map_err(|e| anyhow::anyhow!("ground truth channel: {e}"))?;
    *channel = Some(cid);
    Ok(cid)
}
