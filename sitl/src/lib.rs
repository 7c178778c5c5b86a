//! mavins-sitl: the built-in simulated vehicle (trajectories with exact truth, sensor error
//! models from the lecture notes, and a MAVLink emitter that speaks like ArduPilot).
