//! The simulation: traffic stepping, sensor sampling and the time-ordered event stream.
//!
//! The traffic is integrated at the scenario's fixed `step_secs`; every sensor keeps its own
//! clock (its own rate, a random initial phase, the radar a cycle jitter) and samples the
//! vehicles at its own times by linear interpolation between the two surrounding steps. Events
//! come out ordered by their timestamp (ties: camera, radar, dGPS). Random streams: one ChaCha8
//! stream per subsystem (traffic, camera, radar, dGPS, site survey) derived from the scenario
//! seed, so changing, say, the camera noise leaves the traffic unchanged.

use std::collections::{HashMap, VecDeque};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use trajx_core::{
    DetectionFrame, ObjectClass, RadarFrame, SampleKind, SensorId, Sensors, Timestamp, TrackId,
    Trajectory, TrajectoryFrame, TrajectoryPoint,
};

use crate::camera::{CameraModel, CameraObservation};
use crate::dgps::{DgpsFix, DgpsModel};
use crate::radar::{RadarModel, RadarObservation};
use crate::site::SiteDescription;
use crate::traffic::{Traffic, VehicleState};
use crate::{RadarOutput, Scenario, SimError};

/// What happened.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum SimEventKind {
    /// A camera frame's raw detections.
    CameraFrame(DetectionFrame),
    /// A radar cycle's typed object list.
    RadarFrame(RadarFrame),
    /// The same cycle as the radar's wire datagram (ARS548 object list, method 329).
    RadarDatagram {
        /// The radar.
        sensor: SensorId,
        /// The UDP payload.
        bytes: Vec<u8>,
    },
    /// A fix of the test vehicle's dGPS.
    Dgps(DgpsFix),
}

/// One event of the stream.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimEvent {
    /// When it happened, by the setup's clock (dGPS fixes carry the vehicle's clock inside).
    pub t: Timestamp,
    /// What happened.
    pub kind: SimEventKind,
}

/// One ground-truth sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TruthSample {
    /// Time.
    pub t: Timestamp,
    /// Front centre `[x, y]`, Setup, metres.
    pub position_m: [f64; 2],
    /// Velocity `[vx, vy]`, m/s.
    pub velocity_mps: [f64; 2],
    /// Heading, radians.
    pub heading_rad: f64,
    /// Lane index (0 leftmost; the acceleration lane is `main_lanes`).
    pub lane: u8,
}

/// The ground truth of one vehicle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VehicleTruth {
    /// Simulator id.
    pub id: u64,
    /// Class.
    pub class: ObjectClass,
    /// Length, metres.
    pub length_m: f64,
    /// Width, metres.
    pub width_m: f64,
    /// Height, metres.
    pub height_m: f64,
    /// Test-vehicle run index, for the test vehicle.
    pub test_run: Option<usize>,
    /// Samples in time order.
    pub samples: Vec<TruthSample>,
}

impl VehicleTruth {
    /// As a [`Trajectory`] in the Setup frame (zero covariance, every sample "measured").
    #[must_use]
    pub fn to_trajectory(&self) -> Trajectory {
        Trajectory {
            track_id: TrackId(self.id),
            class: self.class,
            class_votes: trajx_core::ClassVotes::default(),
            length_m: Some(self.length_m),
            width_m: Some(self.width_m),
            height_m: Some(self.height_m),
            frame: TrajectoryFrame::Setup,
            points: self
                .samples
                .iter()
                .map(|s| TrajectoryPoint {
                    t: s.t,
                    position_m: s.position_m,
                    velocity_mps: s.velocity_mps,
                    heading_rad: s.heading_rad,
                    covariance: [[0.0; 4]; 4],
                    kind: SampleKind::Measured,
                    sensors: Sensors::NONE,
                    lane: None,
                })
                .collect(),
        }
    }
}

/// Which random stream a subsystem draws from.
#[derive(Debug, Clone, Copy)]
#[repr(u64)]
enum Stream {
    Traffic = 1,
    Camera = 2,
    Radar = 3,
    Dgps = 4,
    Survey = 5,
}

fn rng_for(seed: u64, stream: Stream) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream as u64);
    r
}

/// A running simulation; iterate it for the time-ordered [`SimEvent`]s.
#[derive(Debug)]
pub struct Simulation {
    scenario: Scenario,
    t0: Timestamp,
    traffic: Traffic,
    camera: CameraModel,
    radar: RadarModel,
    dgps: DgpsModel,
    site: SiteDescription,
    rng_traffic: ChaCha8Rng,
    rng_camera: ChaCha8Rng,
    rng_radar: ChaCha8Rng,
    rng_dgps: ChaCha8Rng,
    steps: u64,
    t_secs: f64,
    prev: Vec<VehicleState>,
    cur: Vec<VehicleState>,
    next_camera_secs: f64,
    next_radar_secs: f64,
    next_dgps_secs: f64,
    next_truth_secs: f64,
    pending: VecDeque<SimEvent>,
    truth: Vec<VehicleTruth>,
    truth_index: HashMap<u64, usize>,
    keep_labels: bool,
    camera_labels: Vec<CameraObservation>,
    radar_labels: Vec<RadarObservation>,
    done: bool,
}

impl Simulation {
    /// Prepares a run of `scenario` (validated first).
    ///
    /// # Errors
    /// [`SimError::InvalidScenario`] from [`Scenario::validate`]; [`SimError::Map`] when an
    /// OpenDRIVE road cannot be built.
    pub fn new(scenario: &Scenario) -> Result<Self, SimError> {
        scenario.validate()?;
        let mut rng_traffic = rng_for(scenario.seed, Stream::Traffic);
        let mut rng_camera = rng_for(scenario.seed, Stream::Camera);
        let mut rng_radar = rng_for(scenario.seed, Stream::Radar);
        let rng_dgps = rng_for(scenario.seed, Stream::Dgps);
        let mut rng_survey = rng_for(scenario.seed, Stream::Survey);
        let road = crate::road::Road::from_config(&scenario.road)?;
        let site = SiteDescription::build_on(scenario, &road, &mut rng_survey)?;
        let traffic = Traffic::new(scenario, road, &mut rng_traffic);
        let next_camera_secs = rng_camera.r#gen::<f64>() / scenario.camera.rate_hz;
        let next_radar_secs = rng_radar.r#gen::<f64>() * scenario.radar.cycle_secs;
        Ok(Self {
            scenario: scenario.clone(),
            t0: Timestamp::from_nanos(scenario.start_unix_secs.saturating_mul(1_000_000_000)),
            camera: CameraModel::new(&scenario.camera)?,
            radar: RadarModel::new(&scenario.radar, scenario.road.guard_rail_y_m),
            dgps: DgpsModel::new(&scenario.dgps)?,
            site,
            traffic,
            rng_traffic,
            rng_camera,
            rng_radar,
            rng_dgps,
            steps: 0,
            t_secs: 0.0,
            prev: Vec::new(),
            cur: Vec::new(),
            next_camera_secs,
            next_radar_secs,
            next_dgps_secs: 0.0,
            next_truth_secs: 0.0,
            pending: VecDeque::new(),
            truth: Vec::new(),
            truth_index: HashMap::new(),
            keep_labels: false,
            camera_labels: Vec::new(),
            radar_labels: Vec::new(),
            done: false,
        })
    }

    /// Also keep every camera and radar observation with its truth labels (for tests, plots
    /// and analysis; costs memory).
    #[must_use]
    pub fn with_labels(mut self) -> Self {
        self.keep_labels = true;
        self
    }

    /// The scenario.
    #[must_use]
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// Wall-clock time of the simulation start.
    #[must_use]
    pub fn start_time(&self) -> Timestamp {
        self.t0
    }

    /// Simulated seconds so far.
    #[must_use]
    pub fn elapsed_secs(&self) -> f64 {
        self.t_secs
    }

    /// The road the traffic drives on.
    #[must_use]
    pub fn road(&self) -> &crate::road::Road {
        self.traffic.road()
    }

    /// The site description (camera, survey points, radar mount, geodetic anchor).
    #[must_use]
    pub fn site(&self) -> &SiteDescription {
        &self.site
    }

    /// Ground truth recorded so far (complete once the iterator is exhausted), in order of
    /// appearance.
    #[must_use]
    pub fn ground_truth(&self) -> &[VehicleTruth] {
        &self.truth
    }

    /// Labelled camera observations so far (only with [`Simulation::with_labels`]).
    #[must_use]
    pub fn camera_observations(&self) -> &[CameraObservation] {
        &self.camera_labels
    }

    /// Labelled radar observations so far (only with [`Simulation::with_labels`]).
    #[must_use]
    pub fn radar_observations(&self) -> &[RadarObservation] {
        &self.radar_labels
    }

    /// The vehicles on the road at the current step.
    #[must_use]
    pub fn vehicles(&self) -> &[VehicleState] {
        &self.cur
    }

    /// Runs to the end, discarding events, and returns the number of events produced.
    pub fn run_to_end(&mut self) -> usize {
        self.by_ref().count()
    }

    /// States interpolated to `t_secs` within the last step.
    fn states_at(&self, t_secs: f64) -> Vec<VehicleState> {
        let dt = self.scenario.step_secs;
        let w = ((t_secs - (self.t_secs - dt)) / dt).clamp(0.0, 1.0);
        self.cur
            .iter()
            .map(|c| match self.prev.binary_search_by_key(&c.id, |p| p.id) {
                Ok(i) => self.prev[i].lerp(c, w),
                Err(_) => *c,
            })
            .collect()
    }

    fn record_truth(&mut self) {
        let t = self.t0.add_secs(self.t_secs);
        for v in &self.cur {
            let idx = *self.truth_index.entry(v.id).or_insert_with(|| {
                self.truth.push(VehicleTruth {
                    id: v.id,
                    class: v.class,
                    length_m: v.length_m,
                    width_m: v.width_m,
                    height_m: v.height_m,
                    test_run: v.test_run,
                    samples: Vec::new(),
                });
                self.truth.len() - 1
            });
            self.truth[idx].samples.push(TruthSample {
                t,
                position_m: v.position_m,
                velocity_mps: v.velocity_mps,
                heading_rad: v.heading_rad,
                lane: v.lane,
            });
        }
    }

    fn advance(&mut self) {
        let dt = self.scenario.step_secs;
        if self.steps == 0 {
            self.cur = self.traffic.states(0.0);
            self.record_truth();
            self.next_truth_secs = self.scenario.truth_interval_secs;
        }
        self.traffic.step(self.t_secs, dt, &mut self.rng_traffic);
        self.steps += 1;
        {
            self.t_secs = self.steps as f64 * dt;
        }
        self.prev = std::mem::take(&mut self.cur);
        self.cur = self.traffic.states(self.t_secs);
        let gone = self.traffic.take_finished();
        if !gone.is_empty() {
            self.camera.forget(&gone);
            self.radar.forget(&gone);
        }
        if self.t_secs + 1e-9 >= self.next_truth_secs {
            self.record_truth();
            self.next_truth_secs += self.scenario.truth_interval_secs;
        }
        let end = self.scenario.duration_secs.min(self.t_secs);
        let mut events: Vec<(Timestamp, u8, SimEventKind)> = Vec::new();
        while self.next_camera_secs <= end {
            let ts = self.next_camera_secs;
            let states = self.states_at(ts);
            let obs = self
                .camera
                .observe(self.t0.add_secs(ts), &states, &mut self.rng_camera);
            events.push((obs.frame.t, 0, SimEventKind::CameraFrame(obs.frame.clone())));
            if self.keep_labels {
                self.camera_labels.push(obs);
            }
            self.next_camera_secs += 1.0 / self.scenario.camera.rate_hz;
        }
        while self.next_radar_secs <= end {
            let ts = self.next_radar_secs;
            let states = self.states_at(ts);
            let t = self.t0.add_secs(ts);
            let obs = self.radar.observe(t, &states, &mut self.rng_radar);
            if self.scenario.radar.output == RadarOutput::Both {
                match trajx_sensors::ars548::encode_radar_objects(t, &obs.frame.objects) {
                    Ok(bytes) => events.push((
                        t,
                        1,
                        SimEventKind::RadarDatagram {
                            sensor: obs.frame.sensor,
                            bytes,
                        },
                    )),
                    Err(e) => tracing::warn!(error = %e, "ARS548 encoding failed, cycle skipped"),
                }
            }
            events.push((t, 1, SimEventKind::RadarFrame(obs.frame.clone())));
            if self.keep_labels {
                self.radar_labels.push(obs);
            }
            let jitter: f64 = self.rng_radar.sample(StandardNormal);
            self.next_radar_secs += (self.scenario.radar.cycle_secs
                + self.scenario.radar.cycle_jitter_secs * jitter)
                .max(self.scenario.radar.cycle_secs * 0.5);
        }
        while self.next_dgps_secs <= end {
            let ts = self.next_dgps_secs;
            for v in self.states_at(ts) {
                let Some(run) = v.test_run else { continue };
                let a = self.scenario.test_vehicle.antenna_offset_m;
                let p = v.point_from_front(a[0], a[1]);
                match self.dgps.fix(
                    self.t0,
                    ts,
                    run,
                    [p[0], p[1], a[2]],
                    v.heading_rad,
                    v.speed_mps(),
                    &mut self.rng_dgps,
                ) {
                    Ok(fix) => events.push((fix.t_true, 2, SimEventKind::Dgps(fix))),
                    Err(e) => tracing::warn!(error = %e, "dGPS fix skipped"),
                }
            }
            self.next_dgps_secs += 1.0 / self.scenario.dgps.rate_hz;
        }
        events.sort_by_key(|e| (e.0, e.1));
        self.pending
            .extend(events.into_iter().map(|(t, _, kind)| SimEvent { t, kind }));
        if self.t_secs >= self.scenario.duration_secs {
            self.done = true;
        }
    }
}

impl Iterator for Simulation {
    type Item = SimEvent;

    fn next(&mut self) -> Option<SimEvent> {
        while self.pending.is_empty() && !self.done {
            self.advance();
        }
        self.pending.pop_front()
    }
}
