//! Plausible ranges: the values a real manipulator and a real control loop can have. A value
//! outside is a typo or a unit mistake (millimetres for metres, seconds for microseconds), or
//! an attack on the daemon (a 1e308 m link overflows every product it enters and makes the
//! tools compute non-finite poses); each is rejected by `check-config` with the key, the value
//! and the range. The same ranges are listed in README.md's configuration table.

/// Longest link L1..L4, m. The longest industrial arms reach about 4 m; 10 m leaves room for
/// gantry-sized builds and still catches a length typed in millimetres.
pub const LINK_MAX_M: f64 = 10.0;
/// Shortest link that must be positive (L1..L3), m: 0.1 mm is below any machined link; a
/// smaller one is a unit mistake, and makes the arm singular nearly everywhere.
pub const LINK_MIN_M: f64 = 1e-4;
/// Largest wrist offset L, m. The commercial wrist's is 0.041 m; at 1 m it is no longer a
/// wrist, and the Position/Orientation Iteration, which relies on L small against the arm,
/// stops converging.
pub const WRIST_OFFSET_MAX_M: f64 = 1.0;
/// Largest |zero-offset-shift|, m: a shift of the wrist offset's order (at most
/// [`WRIST_OFFSET_MAX_M`]).
pub const SHIFT_MAX_M: f64 = 1.0;
/// Largest |limit| or |home| of a revolute joint, degrees: ten turns (cable-wrapped joints
/// rarely allow two).
pub const REVOLUTE_MAX_DEG: f64 = 3600.0;
/// Largest |limit| or |home| of a prismatic joint, m: a 100 m gantry axis.
pub const PRISMATIC_MAX_M: f64 = 100.0;
/// Slowest velocity limit, rad/s or m/s: 1e-6 rad/s is 0.2 degrees an hour; a limit below
/// means a joint that never arrives (1e-300 is a typo, not a limit).
pub const VELOCITY_MIN: f64 = 1e-6;
/// Fastest velocity limit, rad/s or m/s: 1e4 rad/s is 95,000 rpm, far past any joint; a
/// larger one limits nothing (leave the key out for no limit).
pub const VELOCITY_MAX: f64 = 1e4;
/// Slowest acceleration limit, rad/s² or m/s²: 1e-3 rad/s² takes half an hour to reach
/// 2 rad/s.
pub const ACCELERATION_MIN: f64 = 1e-3;
/// Fastest acceleration limit, rad/s² or m/s²: 1e5 rad/s² is far past any drive (a
/// Franka joint allows 15).
pub const ACCELERATION_MAX: f64 = 1e5;
/// Smallest jerk limit, rad/s³ or m/s³.
pub const JERK_MIN: f64 = 1e-2;
/// Largest jerk limit, rad/s³ or m/s³: 1e7 is past any drive (a Franka joint allows 7,500).
pub const JERK_MAX: f64 = 1e7;
/// Largest following-error bound of a revolute joint, degrees.
pub const FOLLOWING_ERROR_MAX_DEG: f64 = 180.0;
/// Largest following-error bound of a prismatic joint, m.
pub const FOLLOWING_ERROR_MAX_M: f64 = 1.0;
/// Longest `loop.state-timeout-ms`, ms: a drive silent for a second has gone.
pub const STATE_TIMEOUT_MAX_MS: f64 = 1000.0;
/// Longest `loop.stall-timeout-ms`, ms: every drive has timed out after a second without a
/// setpoint.
pub const STALL_TIMEOUT_MAX_MS: f64 = 1000.0;
/// Tightest `solver.eps`, m: 1e-12 m is 10,000 times f64 rounding at 1 m; a smaller one
/// cannot be met and every solve runs out its iteration budget.
pub const EPS_MIN_M: f64 = 1e-12;
/// Loosest `solver.eps`, m: a 10 cm position error is no solution.
pub const EPS_MAX_M: f64 = 0.1;
/// Largest `solver.orientation-tolerance` (the sine of the rotation error): 1 accepts any
/// orientation.
pub const ORIENTATION_TOLERANCE_MAX: f64 = 1.0;
/// Shortest `loop.deadline-us`, µs: 1 µs is below the wake-up latency of any kernel, so a
/// shorter deadline makes every tick a miss and adds a deadline-log record per tick.
pub const DEADLINE_MIN_US: f64 = 1.0;
/// Longest `loop.deadline-us`, in periods: a tick 10 periods late has already made the
/// pacer skip 10 periods, which is counted on its own; a later deadline measures nothing.
pub const DEADLINE_MAX_PERIODS: f64 = 10.0;
/// Longest `loop.stale-timeout-ms`, ms: a controller silent for a minute has gone; holding
/// its last pose longer is not "tracking". (The shortest is one period.)
pub const STALE_TIMEOUT_MAX_MS: f64 = 60_000.0;
/// Longest `loop.command-delay-ms` and `loop.command-delay-max-ms`, in periods: the daemon
/// keeps 1024 commands (`dujd::path::KNOTS`) at least `2 × (delay-max + stall-timeout) / 1024`
/// apart, so every command of a controller at the loop's rate is kept while the two sum to 512
/// periods or less; a longer delay would thin even such a controller's path.
pub const COMMAND_DELAY_MAX_PERIODS: u64 = 512;
/// Slowest `loop.rate-hz`, Hz.
pub const RATE_MIN_HZ: f64 = 1.0;

/// Fastest `loop.rate-hz`, Hz (a 50 µs period).
pub const RATE_MAX_HZ: f64 = 20_000.0;

/// Slowest `loop.status-rate-hz`, Hz: one status a minute. (The fastest is one per tick.)
pub const STATUS_RATE_MIN_HZ: f64 = 1.0 / 60.0;
/// Shortest `loop.summary-interval-s`, s: each summary is a ~0.5 kB log record, so 1e-12 s
/// means one per tick, 0.5 MB/s at 1 kHz; 0.1 s is 5 kB/s.
pub const SUMMARY_INTERVAL_MIN_S: f64 = 0.1;
/// Longest `loop.summary-interval-s`, s: a day.
pub const SUMMARY_INTERVAL_MAX_S: f64 = 86_400.0;
/// Longest `name`, bytes: it appears in every service name (iceoryx2 limits their length),
/// the node name and every log line.
pub const NAME_MAX_BYTES: usize = 64;
/// `remote.setpoint-every`: at most one copy in 10,000 setpoints.
pub const SETPOINT_EVERY_MAX: i64 = 10_000;
/// Fastest `twist.max-linear-speed`, m/s: no teleop moves a tool at 10 m/s.
pub const TWIST_SPEED_MAX_M_S: f64 = 10.0;
/// Fastest `twist.max-angular-speed`, deg/s: ten turns a second.
pub const TWIST_ANGULAR_SPEED_MAX_DEG_S: f64 = 3600.0;
/// Largest `[tool] position` component, m: a tool two metres long is a second arm.
pub const TOOL_OFFSET_MAX_M: f64 = 2.0;
/// Largest `[base] position` component, m: a cell of 100 m.
pub const BASE_OFFSET_MAX_M: f64 = 100.0;
/// Largest coordinate of a fence face's point, a box corner or a fixed capsule's end, m.
pub const CELL_MAX_M: f64 = 100.0;
/// Largest `fence.margin`, `fence.slowdown-distance`, `collision.margin`,
/// `collision.slowdown-distance`, m.
pub const GUARD_DISTANCE_MAX_M: f64 = 1.0;
/// Largest capsule radius, m.
pub const CAPSULE_RADIUS_MAX_M: f64 = 1.0;
/// Most fence faces (a box has six): every one is checked against every link every tick.
pub const FENCE_FACES_MAX: usize = 32;
/// Most fixed capsules in `[collision]`.
pub const FIXED_CAPSULES_MAX: usize = 8;
