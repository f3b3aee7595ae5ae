//! The MCAP flight log of a run ([`McapLog`]): one channel per record type, JSON messages
//! described by JSON Schemas, for Foxglove Studio and PlotJuggler (`docs/flight-logs.md`).
//!
//! Every logged [`Sample`] gives one message on each channel of [`CHANNELS`], at
//! `log_time = publish_time = t` (ns of simulated time); the MPC's plan goes to
//! [`PLAN_TOPIC`] once per outer tick (on the first sample after it, `publish_time` the
//! tick's time). A field's name is its CSV column where the CSV has it, so its value is the
//! same number: floats are written in Rust's shortest round-trip form, as in the CSV, and a
//! non-finite value is `null` (the CSV's `NaN`, `inf`, `-inf`). Messages are written as the
//! run goes; the writer holds one chunk and the chunk index, not the run.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::{self, Seek, Write};

use serde_json::{Map, Value, json};

use crate::record::{MpcPlan, PLAN_LEN, Sample};

/// Topic of the MPC plan channel.
pub const PLAN_TOPIC: &str = "/kestrel/mpc_plan";

/// Schema name of the MCAP metadata record that describes the run.
pub const METADATA_NAME: &str = "kestrel";

/// What goes into a message field: the field's JSON type and its value.
enum FieldValue<'a> {
    Number(f64),
    Integer(u64),
    Text(&'a str),
    Numbers(&'a [f64]),
}

/// Something a channel's fields are handed to, in order: the message writer, or the schema
/// builder. One function per channel feeds both, so the schema always matches the messages.
trait Fields {
    fn field(&mut self, name: &str, description: &str, value: FieldValue<'_>);

    fn number(&mut self, name: &str, description: &str, value: f64) {
        self.field(name, description, FieldValue::Number(value));
    }

    fn integer(&mut self, name: &str, description: &str, value: u64) {
        self.field(name, description, FieldValue::Integer(value));
    }

    fn text(&mut self, name: &str, description: &str, value: &str) {
        self.field(name, description, FieldValue::Text(value));
    }

    /// Three fields `{prefix}{axis}{suffix}` for the axes.
    fn vector(&mut self, names: [&str; 3], description: &str, value: &[f64; 3]) {
        for (name, v) in names.into_iter().zip(value) {
            self.number(name, description, *v);
        }
    }
}

/// One channel: topic, schema name and title, and its fields for a sample.
pub struct ChannelSpec {
    /// MCAP topic.
    pub topic: &'static str,
    /// Schema name.
    pub schema: &'static str,
    /// What the channel holds (the schema's `description`).
    pub description: &'static str,
    fields: fn(&Sample, &mut dyn Fields),
}

impl std::fmt::Debug for ChannelSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ChannelSpec")
            .field("topic", &self.topic)
            .finish_non_exhaustive()
    }
}

const TIME: &str = "Simulated time of the sample, s";

fn state(s: &Sample, f: &mut dyn Fields) {
    f.number("t_s", TIME, s.time);
    f.vector(["x_m", "y_m", "z_m"], "True position p, m", &s.position);
    f.vector(
        ["vx_mps", "vy_mps", "vz_mps"],
        "True velocity v, m/s",
        &s.velocity,
    );
    f.vector(
        ["roll_rad", "pitch_rad", "yaw_rad"],
        "True Euler attitude [phi theta psi], eq. (1), rad",
        &s.attitude,
    );
    f.vector(
        ["p_radps", "q_radps", "r_radps"],
        "True body rate [p q r], rad/s",
        &s.body_rate,
    );
    f.vector(
        ["ax_mps2", "ay_mps2", "az_mps2"],
        "True translational acceleration, eq. (4), m/s^2",
        &s.acceleration,
    );
    f.number(
        "position_error_m",
        "Position error |p - p^r|, eq. (35), m",
        s.position_error(),
    );
    f.number(
        "tilt_deg",
        "Tilt of the body z axis from vertical, deg",
        s.tilt_deg(),
    );
}

fn measured(s: &Sample, f: &mut dyn Fields) {
    let m = &s.measured;
    f.number("t_s", TIME, s.time);
    f.vector(
        ["x_meas_m", "y_meas_m", "z_meas_m"],
        "Measured position the controller was given, m",
        &m.position,
    );
    f.vector(
        ["vx_meas_mps", "vy_meas_mps", "vz_meas_mps"],
        "Measured velocity the controller was given, m/s",
        &m.velocity,
    );
    f.vector(
        ["roll_meas_rad", "pitch_meas_rad", "yaw_meas_rad"],
        "Measured Euler attitude the controller was given, rad",
        &m.attitude,
    );
    f.vector(
        ["p_meas_radps", "q_meas_radps", "r_meas_radps"],
        "Measured body rate the controller was given, rad/s",
        &m.body_rate,
    );
}

fn reference(s: &Sample, f: &mut dyn Fields) {
    f.number("t_s", TIME, s.time);
    f.vector(
        ["x_ref_m", "y_ref_m", "z_ref_m"],
        "Position reference p^r at t, eq. (32), m",
        &s.position_ref,
    );
    f.vector(
        ["vx_ref_mps", "vy_ref_mps", "vz_ref_mps"],
        "Velocity reference v^r at t, m/s",
        &s.velocity_ref,
    );
    let [yaw, yaw_rate] = s.control.yaw_reference;
    f.number(
        "yaw_ref_in_rad",
        "Yaw command psi_d given to the cascade, rad",
        yaw,
    );
    f.number(
        "yaw_rate_ref_in_radps",
        "Yaw-rate command given to the cascade, rad/s",
        yaw_rate,
    );
}

fn mpc(s: &Sample, f: &mut dyn Fields) {
    let c = &s.control;
    f.number("t_s", TIME, s.time);
    f.integer(
        "outer_tick",
        "1 when the last inner tick ran the outer loop, else 0",
        u64::from(c.outer_ran),
    );
    f.vector(
        ["ax_cmd_mps2", "ay_cmd_mps2", "az_cmd_mps2"],
        "MPC acceleration command a_c, eq. (10), m/s^2",
        &c.acceleration_cmd,
    );
    f.vector(
        ["ax_flat_mps2", "ay_flat_mps2", "az_flat_mps2"],
        "Acceleration the flatness mapping asks for after its limits a_f, eq. (11), m/s^2",
        &c.flatness_acceleration,
    );
    f.vector(
        ["dhat_x_mps2", "dhat_y_mps2", "dhat_z_mps2"],
        "Disturbance estimate d^ of the offset-free estimator (0 when off), m/s^2",
        &c.disturbance_estimate,
    );
    f.text(
        "qp_status",
        "QP outcome of the last outer tick",
        c.qp_status,
    );
    f.integer(
        "qp_iterations",
        "Iterations of the last QP solve, count",
        u64::from(c.qp_iterations),
    );
    f.text("solver", "Solver that answered the last QP", c.solver);
}

fn attitude(s: &Sample, f: &mut dyn Fields) {
    let c = &s.control;
    f.number("t_s", TIME, s.time);
    f.vector(
        ["roll_ref_rad", "pitch_ref_rad", "yaw_ref_rad"],
        "Attitude reference [phi_d theta_d psi_d] of eq. (6), from eq. (12)-(13), rad",
        &c.attitude_ref,
    );
    f.vector(
        [
            "roll_rate_ref_radps",
            "pitch_rate_ref_radps",
            "yaw_rate_ref_radps",
        ],
        "Euler-rate reference of eq. (6), rad/s",
        &c.attitude_rate_ref,
    );
    f.vector(
        ["s_roll_radps", "s_pitch_radps", "s_yaw_radps"],
        "Sliding surface s, eq. (16), rad/s",
        &c.sliding_surface,
    );
    f.vector(
        [
            "k_eff_roll_radps2",
            "k_eff_pitch_radps2",
            "k_eff_yaw_radps2",
        ],
        "Effective switching gain K_eff = K_2 + gamma^, eq. (19), rad/s^2",
        &c.switching_gain,
    );
    let [roll_error, pitch_error] = s.roll_pitch_error();
    f.number(
        "roll_error_rad",
        "Roll minus its reference phi_d, eq. (36), rad",
        roll_error,
    );
    f.number(
        "pitch_error_rad",
        "Pitch minus its reference theta_d, eq. (36), rad",
        pitch_error,
    );
}

fn command(s: &Sample, f: &mut dyn Fields) {
    let c = &s.control;
    f.number("t_s", TIME, s.time);
    f.number(
        "uz_cmd_n",
        "Commanded thrust U_z relative to hover, GF of eq. (7), N",
        c.gf[0],
    );
    f.number(
        "tau_roll_cmd_nm",
        "Commanded roll torque, GF of eq. (7), N m",
        c.gf[1],
    );
    f.number(
        "tau_pitch_cmd_nm",
        "Commanded pitch torque, GF of eq. (7), N m",
        c.gf[2],
    );
    f.number(
        "tau_yaw_cmd_nm",
        "Commanded yaw torque, GF of eq. (7), N m",
        c.gf[3],
    );
    f.number(
        "roll_pitch_torque_nm",
        "Roll-pitch torque effort |[tau_phi tau_theta]|, N m",
        c.gf[1].hypot(c.gf[2]),
    );
}

fn rotors(s: &Sample, f: &mut dyn Fields) {
    let c = &s.control;
    f.number("t_s", TIME, s.time);
    let names = [
        "rotor0_cmd_n",
        "rotor1_cmd_n",
        "rotor2_cmd_n",
        "rotor3_cmd_n",
    ];
    for (name, v) in names
        .into_iter()
        .zip(c.rotor_thrusts.unwrap_or([f64::NAN; 4]))
    {
        f.number(
            name,
            "Rotor thrust the cascade allocated (null without allocation), N",
            v,
        );
    }
    f.integer(
        "allocation_limits",
        "Allocation gave up: bit 0 roll-pitch scaled, bit 1 thrust moved, bit 2 yaw scaled",
        u64::from(c.allocation_limits),
    );
    f.integer(
        "rotor_saturation",
        "Rotors at a thrust limit in the actuator model, bitmask (0 when the model is off)",
        u64::from(s.rotor_saturation),
    );
    let names = [
        "uz_plant_n",
        "tau_roll_plant_nm",
        "tau_pitch_plant_nm",
        "tau_yaw_plant_nm",
    ];
    for (name, v) in names.into_iter().zip(s.applied) {
        f.number(
            name,
            "GF reaching the plant, actuator output plus dGF, eq. (33), N or N m",
            v,
        );
    }
}

fn disturbance(s: &Sample, f: &mut dyn Fields) {
    f.number("t_s", TIME, s.time);
    let names = [
        "uz_dist_n",
        "tau_roll_dist_nm",
        "tau_pitch_dist_nm",
        "tau_yaw_dist_nm",
    ];
    for (name, v) in names.into_iter().zip(s.disturbance) {
        f.number(
            name,
            "Generalized-input disturbance dGF, eq. (33), N or N m",
            v,
        );
    }
    f.vector(
        ["wind_x_n", "wind_y_n", "wind_z_n"],
        "Inertial force of the [[wind]] forces on the plant, N",
        &s.wind,
    );
    f.vector(
        ["d_x_mps2", "d_y_mps2", "d_z_mps2"],
        "True disturbance in the estimator's model, p'' - a_f, m/s^2",
        &s.true_disturbance(),
    );
}

fn faults(s: &Sample, f: &mut dyn Fields) {
    let c = &s.control;
    f.number("t_s", TIME, s.time);
    f.text(
        "fault",
        "Stages that reported a fault on the last inner tick, joined by + (none when healthy)",
        c.fault,
    );
    f.integer(
        "faulted",
        "1 when the last inner tick reported a fault, else 0",
        u64::from(c.fault != "none"),
    );
    f.text(
        "qp_status",
        "QP outcome of the last outer tick",
        c.qp_status,
    );
}

fn plan(s: &Sample, f: &mut dyn Fields) {
    let default = MpcPlan::default();
    let p = s.control.plan.as_deref().unwrap_or(&default);
    f.number(
        "t_s",
        "Time of the outer tick that made the plan, s",
        p.time,
    );
    let mut times = [0.0; PLAN_LEN];
    for (k, t) in times.iter_mut().enumerate() {
        *t = p.time + (k + 1) as f64 * p.sample_time;
    }
    f.field(
        "t_pred_s",
        "Times of the predicted states, t + k T_s for k = 1..N, s",
        FieldValue::Numbers(&times),
    );
    let columns = |rows: &[[f64; 3]; PLAN_LEN], axis: usize| -> [f64; PLAN_LEN] {
        let mut out = [0.0; PLAN_LEN];
        for (o, r) in out.iter_mut().zip(rows) {
            *o = r[axis];
        }
        out
    };
    let series: [(&str, &str, &[[f64; 3]; PLAN_LEN], usize); 15] = [
        (
            "x_m",
            "Predicted x at t + k T_s, eq. (9), m",
            &p.position,
            0,
        ),
        (
            "y_m",
            "Predicted y at t + k T_s, eq. (9), m",
            &p.position,
            1,
        ),
        (
            "z_m",
            "Predicted z at t + k T_s, eq. (9), m",
            &p.position,
            2,
        ),
        ("vx_mps", "Predicted vx, eq. (9), m/s", &p.velocity, 0),
        ("vy_mps", "Predicted vy, eq. (9), m/s", &p.velocity, 1),
        ("vz_mps", "Predicted vz, eq. (9), m/s", &p.velocity, 2),
        (
            "ax_mps2",
            "Planned x acceleration u_k, eq. (10), m/s^2",
            &p.acceleration,
            0,
        ),
        (
            "ay_mps2",
            "Planned y acceleration u_k, eq. (10), m/s^2",
            &p.acceleration,
            1,
        ),
        (
            "az_mps2",
            "Planned z acceleration u_k, eq. (10), m/s^2",
            &p.acceleration,
            2,
        ),
        (
            "x_ref_m",
            "Reference preview x at t + k T_s, eq. (10), m",
            &p.reference_position,
            0,
        ),
        (
            "y_ref_m",
            "Reference preview y at t + k T_s, eq. (10), m",
            &p.reference_position,
            1,
        ),
        (
            "z_ref_m",
            "Reference preview z at t + k T_s, eq. (10), m",
            &p.reference_position,
            2,
        ),
        (
            "vx_ref_mps",
            "Reference preview vx, eq. (10), m/s",
            &p.reference_velocity,
            0,
        ),
        (
            "vy_ref_mps",
            "Reference preview vy, eq. (10), m/s",
            &p.reference_velocity,
            1,
        ),
        (
            "vz_ref_mps",
            "Reference preview vz, eq. (10), m/s",
            &p.reference_velocity,
            2,
        ),
    ];
    for (name, description, rows, axis) in series {
        let values = columns(rows, axis);
        f.field(name, description, FieldValue::Numbers(&values));
    }
}

/// The channels written for every logged sample, in order.
pub const CHANNELS: [ChannelSpec; 9] = [
    ChannelSpec {
        topic: "/kestrel/state",
        schema: "kestrel.State",
        description: "True plant state",
        fields: state,
    },
    ChannelSpec {
        topic: "/kestrel/measured",
        schema: "kestrel.MeasuredState",
        description: "State the controller was given on its last inner tick (sensor model applied)",
        fields: measured,
    },
    ChannelSpec {
        topic: "/kestrel/reference",
        schema: "kestrel.Reference",
        description: "Reference trajectory at t and the yaw command",
        fields: reference,
    },
    ChannelSpec {
        topic: "/kestrel/mpc",
        schema: "kestrel.Mpc",
        description: "Outer loop: MPC command, flatness acceleration, estimator, QP diagnostics",
        fields: mpc,
    },
    ChannelSpec {
        topic: "/kestrel/attitude",
        schema: "kestrel.Attitude",
        description: "Attitude loop: references, sliding surface s and K_eff",
        fields: attitude,
    },
    ChannelSpec {
        topic: "/kestrel/command",
        schema: "kestrel.Command",
        description: "Generalized input GF the cascade commands, eq. (7)",
        fields: command,
    },
    ChannelSpec {
        topic: "/kestrel/rotors",
        schema: "kestrel.Rotors",
        description: "Rotor thrusts, allocation limits, actuator saturation, GF at the plant",
        fields: rotors,
    },
    ChannelSpec {
        topic: "/kestrel/disturbance",
        schema: "kestrel.Disturbance",
        description: "Disturbances: eq. (33) pulses, wind, true disturbance",
        fields: disturbance,
    },
    ChannelSpec {
        topic: "/kestrel/faults",
        schema: "kestrel.Faults",
        description: "Faults the cascade reported",
        fields: faults,
    },
];

/// The plan channel (one message per outer tick).
pub const PLAN_CHANNEL: ChannelSpec = ChannelSpec {
    topic: PLAN_TOPIC,
    schema: "kestrel.MpcPlan",
    description: "MPC plan of an outer tick: N predicted states, planned inputs and the reference preview",
    fields: plan,
};

/// Writes one JSON message.
struct JsonMessage<'a> {
    out: &'a mut String,
    first: bool,
}

fn push_number(out: &mut String, v: f64) {
    if v.is_finite() {
        let _ = write!(out, "{v}");
    } else {
        out.push_str("null");
    }
}

impl Fields for JsonMessage<'_> {
    fn field(&mut self, name: &str, _description: &str, value: FieldValue<'_>) {
        self.out.push(if self.first { '{' } else { ',' });
        self.first = false;
        self.out.push('"');
        self.out.push_str(name);
        self.out.push_str("\":");
        match value {
            FieldValue::Number(v) => push_number(self.out, v),
            FieldValue::Integer(v) => {
                let _ = write!(self.out, "{v}");
            }
            FieldValue::Text(v) => {
                // Labels are fixed identifiers; escape anyway.
                let _ = write!(self.out, "{}", Value::String(v.to_owned()));
            }
            FieldValue::Numbers(values) => {
                self.out.push('[');
                for (i, v) in values.iter().enumerate() {
                    if i > 0 {
                        self.out.push(',');
                    }
                    push_number(self.out, *v);
                }
                self.out.push(']');
            }
        }
    }
}

/// Builds a channel's JSON Schema.
struct SchemaBuilder {
    properties: Map<String, Value>,
    required: Vec<Value>,
}

impl Fields for SchemaBuilder {
    fn field(&mut self, name: &str, description: &str, value: FieldValue<'_>) {
        let number = json!({ "type": ["number", "null"] });
        let property = match value {
            FieldValue::Number(_) => {
                json!({ "type": ["number", "null"], "description": description })
            }
            FieldValue::Integer(_) => {
                json!({ "type": "integer", "minimum": 0, "description": description })
            }
            FieldValue::Text(_) => json!({ "type": "string", "description": description }),
            FieldValue::Numbers(v) => json!({
                "type": "array",
                "items": number,
                "minItems": v.len(),
                "maxItems": v.len(),
                "description": description,
            }),
        };
        self.properties.insert(name.to_owned(), property);
        self.required.push(Value::String(name.to_owned()));
    }
}

/// The JSON Schema of `channel` (draft 2020-12): an object with every field required,
/// each with its unit in the `description`. `null` stands for a non-finite number.
pub fn channel_schema(channel: &ChannelSpec) -> Value {
    let mut builder = SchemaBuilder {
        properties: Map::new(),
        required: Vec::new(),
    };
    (channel.fields)(&Sample::zero(), &mut builder);
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": channel.schema,
        "description": channel.description,
        "type": "object",
        "properties": Value::Object(builder.properties),
        "required": Value::Array(builder.required),
        "additionalProperties": false,
    })
}

/// What the metadata record of the log says about the run.
#[derive(Debug, Clone, PartialEq)]
pub struct LogInfo {
    /// Controller id (`asmc`, `smc`).
    pub controller: String,
    /// Cascade scalar (`f64`, `f32`).
    pub scalar: String,
    /// The scenario as run, TOML (what a replay rebuilds the cascade from).
    pub scenario_toml: String,
    /// Outer period T_s, s.
    pub outer_period: f64,
}

/// Nanoseconds of simulated time `t` (s); 0 for a negative or non-finite time.
pub fn time_ns(t: f64) -> u64 {
    if t.is_finite() && t > 0.0 {
        (t * 1e9).round() as u64
    } else {
        0
    }
}

/// The MCAP log of a run, written one sample at a time.
pub struct McapLog<W: Write + Seek> {
    writer: ::mcap::Writer<W>,
    channels: Vec<u16>,
    plan_channel: u16,
    sequence: u32,
    plan_sequence: u32,
    last_plan: f64,
    message: String,
}

impl<W: Write + Seek> std::fmt::Debug for McapLog<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("McapLog")
            .field("sequence", &self.sequence)
            .finish_non_exhaustive()
    }
}

fn mcap_error(e: ::mcap::McapError) -> io::Error {
    io::Error::other(format!("MCAP: {e}"))
}

impl<W: Write + Seek> McapLog<W> {
    /// Starts the log: header, the metadata record ([`METADATA_NAME`]: controller, scalar,
    /// scenario), the schemas and the channels.
    ///
    /// # Errors
    /// The writer's.
    pub fn new(w: W, info: &LogInfo) -> io::Result<Self> {
        let options = ::mcap::WriteOptions::new()
            .compression(None)
            .profile("")
            .library(concat!("kestrel-sim ", env!("CARGO_PKG_VERSION")));
        let mut writer = options.create(w).map_err(mcap_error)?;
        let metadata = BTreeMap::from([
            ("controller".to_owned(), info.controller.clone()),
            ("scalar".to_owned(), info.scalar.clone()),
            ("scenario".to_owned(), info.scenario_toml.clone()),
            (
                "outer_period_s".to_owned(),
                format!("{}", info.outer_period),
            ),
            ("format".to_owned(), "kestrel-flight-log 1".to_owned()),
        ]);
        writer
            .write_metadata(&::mcap::records::Metadata {
                name: METADATA_NAME.to_owned(),
                metadata,
            })
            .map_err(mcap_error)?;
        let mut add = |spec: &ChannelSpec| -> io::Result<u16> {
            let schema = channel_schema(spec).to_string();
            let id = writer
                .add_schema(spec.schema, "jsonschema", schema.as_bytes())
                .map_err(mcap_error)?;
            writer
                .add_channel(id, spec.topic, "json", &BTreeMap::new())
                .map_err(mcap_error)
        };
        let channels = CHANNELS
            .iter()
            .map(&mut add)
            .collect::<io::Result<Vec<_>>>()?;
        let plan_channel = add(&PLAN_CHANNEL)?;
        Ok(Self {
            writer,
            channels,
            plan_channel,
            sequence: 0,
            plan_sequence: 0,
            last_plan: f64::NAN,
            message: String::with_capacity(4096),
        })
    }

    fn put(&mut self, channel: u16, sequence: u32, log: f64, publish: f64) -> io::Result<()> {
        let header = ::mcap::records::MessageHeader {
            channel_id: channel,
            sequence,
            log_time: time_ns(log),
            publish_time: time_ns(publish),
        };
        self.writer
            .write_to_known_channel(&header, self.message.as_bytes())
            .map_err(mcap_error)
    }

    /// Writes the messages of `s`.
    ///
    /// # Errors
    /// The writer's.
    pub fn write(&mut self, s: &Sample) -> io::Result<()> {
        for (i, spec) in CHANNELS.iter().enumerate() {
            let Some(&channel) = self.channels.get(i) else {
                continue;
            };
            self.message.clear();
            (spec.fields)(
                s,
                &mut JsonMessage {
                    out: &mut self.message,
                    first: true,
                },
            );
            self.message.push('}');
            self.put(channel, self.sequence, s.time, s.time)?;
        }
        self.sequence = self.sequence.wrapping_add(1);
        let plan_time = s.control.plan.as_ref().map_or(f64::NAN, |p| p.time);
        if plan_time.is_finite() && plan_time.to_bits() != self.last_plan.to_bits() {
            self.last_plan = plan_time;
            self.message.clear();
            (PLAN_CHANNEL.fields)(
                s,
                &mut JsonMessage {
                    out: &mut self.message,
                    first: true,
                },
            );
            self.message.push('}');
            self.put(self.plan_channel, self.plan_sequence, s.time, plan_time)?;
            self.plan_sequence = self.plan_sequence.wrapping_add(1);
        }
        Ok(())
    }

    /// Writes the summary and footer and returns the writer.
    ///
    /// # Errors
    /// The writer's.
    pub fn finish(mut self) -> io::Result<W> {
        self.writer.finish().map_err(mcap_error)?;
        let mut w = self.writer.into_inner();
        w.flush()?;
        Ok(w)
    }
}
