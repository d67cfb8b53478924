//! The one-hour benchmark flight shared by `simulate_hour` and `pipeline_hour`: three 100 km
//! rows at 70 m/s with the planned 3-minute turns, cut at 3600 s; 50 Hz INS, 1 Hz
//! post-processed DGPS, 70 lines/s of 256 pixels (the scanner busy for 90 % of the hour).

pub const PLAN: &str = r#"
name = "Benchmark: three 100 km rows"
[patch]
centre_lat_deg = 32.80
centre_lon_deg = -106.25
terrain_height_m = 1175.0
along_m = 100000.0
across_m = 840.0
row_heading_deg = 90.0
[scanner]
altitude_agl_m = 152.4
effective_row_width_m = 280.0
overlap_m = 12.0
[flight]
ground_speed_mps = 70.0
turn_time_s = 180.0
transit_time_h = 0.0
[waypoints]
spacing_m = 1000.0
"#;

pub const SCENARIO: &str = r#"
plan = "plan.toml"
[flight]
duration_s = 3600.0
[ins]
rate_hz = 50.0
[gnss]
mode = "post_processed"
rate_hz = 1.0
[scanner]
pixels = 256
line_rate_hz = 70.0
"#;
