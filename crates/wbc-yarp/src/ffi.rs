//! The C ABI of `shim/wbc_yarp_shim.cpp` (compiled only with YARP, cfg `wbc_yarp`).
//! Every `int` result is 1 on success, 0 on failure with a message in `err`.

use std::ffi::{c_char, c_double, c_int};

#[repr(C)]
pub struct Board {
    _opaque: [u8; 0],
}

/// A reader of one board's `stateExt:o` (`wbcy_state`).
#[repr(C)]
pub struct StateReader {
    _opaque: [u8; 0],
}

#[repr(C)]
pub struct Sensors {
    _opaque: [u8; 0],
}

pub const FT: c_int = 0;
pub const ORIENTATION: c_int = 1;
pub const GYRO: c_int = 2;
pub const ACCELEROMETER: c_int = 3;

unsafe extern "C" {
    pub fn wbcy_network_init(timeout_s: c_double, err: *mut c_char, errlen: usize) -> c_int;
    pub fn wbcy_network_fini();
    pub fn wbcy_now() -> c_double;
    pub fn wbcy_port_exists(name: *const c_char) -> c_int;
    pub fn wbcy_board_axes(
        remote: *const c_char,
        local: *const c_char,
        timeout_s: c_double,
        names: *mut c_char,
        names_len: usize,
        count: *mut c_int,
        err: *mut c_char,
        errlen: usize,
    ) -> c_int;
    pub fn wbcy_board_open(
        joints: *const *const c_char,
        n: c_int,
        remotes: *const *const c_char,
        nremotes: c_int,
        local_prefix: *const c_char,
        carrier: *const c_char,
        timeout_s: c_double,
        err: *mut c_char,
        errlen: usize,
    ) -> *mut Board;
    pub fn wbcy_board_close(b: *mut Board);
    pub fn wbcy_board_missing(b: *mut Board, out: *mut c_char, outlen: usize);
    pub fn wbcy_board_limits(
        b: *mut Board,
        lower: *mut c_double,
        upper: *mut c_double,
        missing: *mut c_int,
        err: *mut c_char,
        errlen: usize,
    ) -> c_int;
    pub fn wbcy_state_open(
        remote: *const c_char,
        local: *const c_char,
        carrier: *const c_char,
        axes: c_int,
        wake_fd: c_int,
        err: *mut c_char,
        errlen: usize,
    ) -> *mut StateReader;
    pub fn wbcy_state_close(s: *mut StateReader);
    pub fn wbcy_state_modes(s: *mut StateReader, modes: *mut c_int, err: *mut c_char, errlen: usize)
        -> c_int;
    pub fn wbcy_board_drop_stream(remote: *const c_char, local_prefix: *const c_char) -> c_int;
    pub fn wbcy_state_read(
        s: *mut StateReader,
        q: *mut c_double,
        dq: *mut c_double,
        tau: *mut c_double,
        stamp: *mut c_double,
        age: *mut c_double,
        arrival_ns: *mut std::ffi::c_ulonglong,
        err: *mut c_char,
        errlen: usize,
    ) -> c_int;
    pub fn wbcy_board_set_modes(b: *mut Board, vocab: c_int, err: *mut c_char, errlen: usize) -> c_int;
    pub fn wbcy_board_set_torques(
        b: *mut Board,
        tau: *const c_double,
        err: *mut c_char,
        errlen: usize,
    ) -> c_int;
    pub fn wbcy_board_hold(b: *mut Board, q: *const c_double, err: *mut c_char, errlen: usize) -> c_int;
    pub fn wbcy_sensors_open(
        remote: *const c_char,
        local: *const c_char,
        timeout_s: c_double,
        err: *mut c_char,
        errlen: usize,
    ) -> *mut Sensors;
    pub fn wbcy_sensors_close(s: *mut Sensors);
    pub fn wbcy_sensors_count(s: *mut Sensors, kind: c_int) -> c_int;
    pub fn wbcy_sensors_name(
        s: *mut Sensors,
        kind: c_int,
        index: c_int,
        out: *mut c_char,
        outlen: usize,
    ) -> c_int;
    pub fn wbcy_sensors_read(
        s: *mut Sensors,
        kind: c_int,
        index: c_int,
        out: *mut c_double,
        stamp: *mut c_double,
        err: *mut c_char,
        errlen: usize,
    ) -> c_int;
}

/// `shim/wbc_yarp_robot.cpp`: the plant served on YARP (`wbc-yarp robot`).
#[repr(C)]
pub struct EmulatedRobot {
    _opaque: [u8; 0],
}

unsafe extern "C" {
    pub fn wbcy_robot_new(mode_timeout_s: c_double) -> *mut EmulatedRobot;
    pub fn wbcy_robot_set_wake_fd(fd: c_int);
    pub fn wbcy_robot_add_part(
        r: *mut EmulatedRobot,
        name: *const c_char,
        joints: *const *const c_char,
        n: c_int,
        lower: *const c_double,
        upper: *const c_double,
        period_s: c_double,
        err: *mut c_char,
        errlen: usize,
    ) -> c_int;
    pub fn wbcy_robot_add_sensors(
        r: *mut EmulatedRobot,
        name: *const c_char,
        ft_names: *const *const c_char,
        nft: c_int,
        imu_name: *const c_char,
        period_ms: c_int,
        err: *mut c_char,
        errlen: usize,
    ) -> c_int;
    pub fn wbcy_robot_close(r: *mut EmulatedRobot);
    pub fn wbcy_robot_part_set_state(
        r: *mut EmulatedRobot,
        k: c_int,
        q: *const c_double,
        dq: *const c_double,
        tau: *const c_double,
        stamp: c_double,
        mode: c_int,
    );
    pub fn wbcy_robot_part_torques(
        r: *mut EmulatedRobot,
        k: c_int,
        tau: *mut c_double,
        when: *mut c_double,
        count: *mut u64,
    );
    pub fn wbcy_robot_sensors_set(
        r: *mut EmulatedRobot,
        k: c_int,
        ft: *const c_double,
        nft: c_int,
        rpy: *const c_double,
        gyro: *const c_double,
        acc: *const c_double,
        stamp: c_double,
    );
    pub fn wbcy_robot_mode_take(id: *mut u64, vocab: *mut c_int) -> c_int;
    pub fn wbcy_robot_mode_answer(id: u64, accepted: c_int);
}
