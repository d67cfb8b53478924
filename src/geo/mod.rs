//! Placeholder: WGS-84 geodesy (filled in by the planner work).
