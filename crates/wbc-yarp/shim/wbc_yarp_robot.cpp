// The C++ side of `wbc-yarp robot`: wbc's plant presented to YARP as an iCub.
//
// Each control board part (torso, left_leg, …) is a device of ours (`wbc_part`) behind a
// real `controlBoard_nws_yarp`, and each sensor server (the legs' F/T, the head's
// inertials) one of ours (`wbc_sensors`) behind a real `multipleanalogsensorsserver`:
// the YARP ports are YARP's own, so every YARP client (yarp rpc, remote_controlboard,
// `wbc-yarp bridge`) talks to them as to the robot. Our devices only hold shared state:
// the Rust side writes the plant's latest state into it and reads what YARP clients set
// (torque references, mode requests) from it. YARP's server threads call the devices
// concurrently with the Rust thread, so every field is behind its part's mutex.
//
// Units are the iCub's: deg, deg/s, N·m, N; the Rust side converts from the channels'
// SI units. Every extern "C" function catches (unwinding into Rust is undefined).

#include <yarp/dev/ControlBoardInterfaces.h>
#include <yarp/dev/DeviceDriver.h>
#include <yarp/dev/Drivers.h>
#include <yarp/dev/MultipleAnalogSensorsInterfaces.h>
#include <yarp/dev/PolyDriver.h>
#include <yarp/os/Log.h>
#include <yarp/os/Property.h>
#include <yarp/os/Time.h>
#include <yarp/sig/Vector.h>

#include <unistd.h>

#include <array>
#include <atomic>
#include <chrono>
#include <cstdint>
#include <condition_variable>
#include <cstdio>
#include <cstring>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

namespace {

void put_err(char* err, size_t errlen, const std::string& msg) {
    if (err != nullptr && errlen > 0) {
        std::snprintf(err, errlen, "%s", msg.c_str());
    }
}

// The plant has one control mode for the whole robot; YARP asks per joint. A request is
// handed to the Rust side (which asks the plant and waits for its answer) through this
// mailbox, and the YARP thread that asked waits for the answer, so that `set icmd cmod`
// replies ok only when the plant accepted.
struct ModeMailbox {
    std::mutex m;
    std::condition_variable cv;
    unsigned long long next_id = 0;      // last request id handed out
    unsigned long long pending_id = 0;   // 0: nothing for the Rust side to take
    int pending_vocab = 0;
    unsigned long long answered_id = 0;  // newest answered request
    bool answered_ok = false;
    double answer_timeout_s = 1.0;

    bool request(int vocab, const std::string& who) {
        std::unique_lock<std::mutex> lock(m);
        unsigned long long id = ++next_id;
        pending_id = id;
        pending_vocab = vocab;
        auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(answer_timeout_s);
        if (!cv.wait_until(lock, deadline, [&] { return answered_id >= id; })) {
            yError("wbc-yarp robot: %s: mode %s not answered by the plant within %.2f s", who.c_str(),
                   yarp::os::Vocab32::decode(vocab).c_str(), answer_timeout_s);
            return false;
        }
        // A later request answered for this one too (same global mode is what counts).
        return answered_ok;
    }
};

ModeMailbox g_modes;

bool known_mode(int vocab) {
    return vocab == VOCAB_CM_POSITION || vocab == VOCAB_CM_POSITION_DIRECT || vocab == VOCAB_CM_TORQUE ||
           vocab == VOCAB_CM_IDLE || vocab == VOCAB_CM_FORCE_IDLE;
}

// One control board part: what the plant last reported and what YARP last asked.
struct Part {
    std::mutex m;
    std::string name;  // "/icub/left_leg"
    std::vector<std::string> joints;
    int n = 0;
    std::vector<double> q, dq, tau, lower, upper;  // deg, deg/s, N·m
    double stamp = 0.0;                             // YARP clock of the plant sample
    bool has_state = false;
    int mode = VOCAB_CM_IDLE;                       // the plant's mode, as YARP reports it
    std::vector<double> ref_tau, ref_pos, ref_speed, ref_acc, ref_vel;
    double ref_tau_time = 0.0;                      // YARP clock of the latest torque reference
    unsigned long long ref_tau_count = 0;

    explicit Part(int n_) : n(n_) {
        for (auto* v : {&q, &dq, &tau, &lower, &upper, &ref_tau, &ref_pos, &ref_vel}) {
            v->assign(n, 0.0);
        }
        ref_speed.assign(n, 10.0);  // deg/s, as a board's default
        ref_acc.assign(n, 1e9);
        lower.assign(n, -360.0);
        upper.assign(n, 360.0);
    }
    bool ok(int j) const { return j >= 0 && j < n; }
};

// One sensor server: F/T sensors or the IMU's three kinds.
struct Sensors {
    mutable std::mutex m;
    std::vector<std::string> ft_names;
    std::vector<std::array<double, 6>> ft;
    std::string imu_name;  // empty: no IMU on this server
    std::array<double, 3> rpy{}, gyro{}, acc{};
    double stamp = 0.0;
    bool has_data = false;  // a plant sample was written (for debugging; reads give zeros before)
};

// Devices find their shared state by index (the `wbc_part`/`wbc_sensors` option), since
// YARP creates them itself inside the network wrappers.
std::mutex g_registry_m;
std::vector<Part*> g_parts;
// An eventfd the Rust loop waits on (with the plant's state event): written on every
// torque reference, so that it is forwarded at once without polling. -1: none.
std::atomic<int> g_wake_fd{-1};
std::vector<Sensors*> g_sensors;

// The part device. Methods on a bad joint index return false (YARP replies [fail]).
class PartDevice : public yarp::dev::DeviceDriver,
                   public yarp::dev::IEncodersTimed,
                   public yarp::dev::IAxisInfo,
                   public yarp::dev::IControlLimits,
                   public yarp::dev::IControlMode,
                   public yarp::dev::ITorqueControl,
                   public yarp::dev::IPositionControl,
                   public yarp::dev::IPositionDirect,
                   public yarp::dev::IVelocityControl {
    Part* p = nullptr;

    using Lock = std::lock_guard<std::mutex>;
    template <typename F>
    bool each(const int n, const int* joints, F f) {
        Lock l(p->m);
        for (int k = 0; k < n; k++) {
            if (!p->ok(joints[k])) return false;
        }
        for (int k = 0; k < n; k++) f(k, joints[k]);
        return true;
    }
    template <typename F>
    bool all(F f) {
        Lock l(p->m);
        for (int j = 0; j < p->n; j++) f(j);
        return true;
    }
    template <typename F>
    bool one(int j, F f) {
        Lock l(p->m);
        if (!p->ok(j)) return false;
        f(j);
        return true;
    }
    bool get(const std::vector<double> Part::*field, int j, double* out) {
        return one(j, [&](int i) { out[0] = (p->*field)[i]; });
    }
    bool get_all(const std::vector<double> Part::*field, double* out) {
        return all([&](int j) { out[j] = (p->*field)[j]; });
    }
    bool set_mode(int vocab) {
        if (!known_mode(vocab)) {
            yError("wbc-yarp robot: %s: control mode %s is not one the plant has (position, torque, idle)",
                   p->name.c_str(), yarp::os::Vocab32::decode(vocab).c_str());
            return false;
        }
        return g_modes.request(vocab, p->name);
    }
    bool set_modes(int n, const int* modes) {
        if (n <= 0) return true;
        for (int k = 1; k < n; k++) {
            if (modes[k] != modes[0]) {
                yError("wbc-yarp robot: %s: the plant has one control mode for all joints; mixed modes refused",
                       p->name.c_str());
                return false;
            }
        }
        return set_mode(modes[0]);
    }
    bool torques_in(const std::vector<double>& t) {
        (void)t;
        p->ref_tau_time = yarp::os::Time::now();
        p->ref_tau_count++;
        int fd = g_wake_fd.load();
        if (fd >= 0) {
            uint64_t one = 1;
            ssize_t w = write(fd, &one, sizeof one);
            (void)w;  // a full counter already wakes the reader
        }
        return true;
    }

public:
    bool open(yarp::os::Searchable& config) override {
        int idx = config.check("wbc_part") ? config.find("wbc_part").asInt32() : -1;
        Lock l(g_registry_m);
        if (idx < 0 || idx >= static_cast<int>(g_parts.size())) {
            yError("wbc_part: opened without a valid wbc_part index (only wbc-yarp robot creates it)");
            return false;
        }
        p = g_parts[idx];
        return true;
    }
    bool close() override { return true; }

    // IEncoders(Timed), IPositionControl, ITorqueControl, … share getAxes.
    bool getAxes(int* ax) override {
        *ax = p->n;
        return true;
    }
    bool resetEncoder(int) override { return false; }
    bool resetEncoders() override { return false; }
    bool setEncoder(int, double) override { return false; }
    bool setEncoders(const double*) override { return false; }
    bool getEncoder(int j, double* v) override { return get(&Part::q, j, v); }
    bool getEncoders(double* v) override { return get_all(&Part::q, v); }
    bool getEncoderSpeed(int j, double* v) override { return get(&Part::dq, j, v); }
    bool getEncoderSpeeds(double* v) override { return get_all(&Part::dq, v); }
    // The plant publishes no accelerations.
    bool getEncoderAcceleration(int j, double* v) override { return one(j, [&](int) { *v = 0.0; }); }
    bool getEncoderAccelerations(double* v) override { return all([&](int j) { v[j] = 0.0; }); }
    bool getEncodersTimed(double* v, double* t) override {
        return all([&](int j) {
            v[j] = p->q[j];
            t[j] = p->stamp;
        });
    }
    bool getEncoderTimed(int j, double* v, double* t) override {
        return one(j, [&](int i) {
            *v = p->q[i];
            *t = p->stamp;
        });
    }

    // IAxisInfo
    bool getAxisName(int j, std::string& name) override {
        return one(j, [&](int i) { name = p->joints[i]; });
    }
    bool getJointType(int j, yarp::dev::JointTypeEnum& type) override {
        return one(j, [&](int) { type = yarp::dev::VOCAB_JOINTTYPE_REVOLUTE; });
    }

    // IControlLimits: the plant's limits; it has no velocity limits (0 0: none).
    bool setLimits(int, double, double) override { return false; }
    bool getLimits(int j, double* lo, double* hi) override {
        return one(j, [&](int i) {
            *lo = p->lower[i];
            *hi = p->upper[i];
        });
    }
    bool setVelLimits(int, double, double) override { return false; }
    bool getVelLimits(int j, double* lo, double* hi) override {
        return one(j, [&](int) { *lo = *hi = 0.0; });
    }

    // IControlMode: every joint reports the plant's mode; a change is a plant request.
    bool getControlMode(int j, int* mode) override { return one(j, [&](int) { *mode = p->mode; }); }
    bool getControlModes(int* modes) override { return all([&](int j) { modes[j] = p->mode; }); }
    bool getControlModes(const int n, const int* joints, int* modes) override {
        return each(n, joints, [&](int k, int) { modes[k] = p->mode; });
    }
    bool setControlMode(const int j, const int mode) override {
        if (!p->ok(j)) return false;
        return set_mode(mode);
    }
    bool setControlModes(const int n, const int* joints, int* modes) override {
        for (int k = 0; k < n; k++) {
            if (!p->ok(joints[k])) return false;
        }
        return set_modes(n, modes);
    }
    bool setControlModes(int* modes) override { return set_modes(p->n, modes); }

    // ITorqueControl
    bool getRefTorques(double* t) override { return get_all(&Part::ref_tau, t); }
    bool getRefTorque(int j, double* t) override { return get(&Part::ref_tau, j, t); }
    bool setRefTorques(const double* t) override {
        Lock l(p->m);
        for (int j = 0; j < p->n; j++) p->ref_tau[j] = t[j];
        return torques_in(p->ref_tau);
    }
    bool setRefTorque(int j, double t) override {
        Lock l(p->m);
        if (!p->ok(j)) return false;
        p->ref_tau[j] = t;
        return torques_in(p->ref_tau);
    }
    bool setRefTorques(const int n, const int* joints, const double* t) override {
        Lock l(p->m);
        for (int k = 0; k < n; k++) {
            if (!p->ok(joints[k])) return false;
        }
        for (int k = 0; k < n; k++) p->ref_tau[joints[k]] = t[k];
        return torques_in(p->ref_tau);
    }
    bool getTorque(int j, double* t) override { return get(&Part::tau, j, t); }
    bool getTorques(double* t) override { return get_all(&Part::tau, t); }
    bool getTorqueRange(int j, double* lo, double* hi) override {
        return one(j, [&](int) {
            *lo = -1e3;
            *hi = 1e3;
        });
    }
    bool getTorqueRanges(double* lo, double* hi) override {
        return all([&](int j) {
            lo[j] = -1e3;
            hi[j] = 1e3;
        });
    }

    // IPositionControl / IPositionDirect: the plant's position mode holds the posture it
    // had at the switch; it takes no set points over the channels. References are kept
    // (and reported) so that clients holding position get consistent answers, and a
    // motion is reported done at once.
    bool positionMove(int j, double ref) override { return one(j, [&](int i) { p->ref_pos[i] = ref; }); }
    bool positionMove(const double* refs) override { return all([&](int j) { p->ref_pos[j] = refs[j]; }); }
    bool positionMove(const int n, const int* joints, const double* refs) override {
        return each(n, joints, [&](int k, int j) { p->ref_pos[j] = refs[k]; });
    }
    bool relativeMove(int j, double d) override { return one(j, [&](int i) { p->ref_pos[i] += d; }); }
    bool relativeMove(const double* d) override { return all([&](int j) { p->ref_pos[j] += d[j]; }); }
    bool relativeMove(const int n, const int* joints, const double* d) override {
        return each(n, joints, [&](int k, int j) { p->ref_pos[j] += d[k]; });
    }
    bool checkMotionDone(int j, bool* flag) override { return one(j, [&](int) { *flag = true; }); }
    bool checkMotionDone(bool* flag) override {
        *flag = true;
        return true;
    }
    bool checkMotionDone(const int n, const int* joints, bool* flag) override {
        return each(n, joints, [&](int, int) { *flag = true; });
    }
    bool setRefSpeed(int j, double v) override { return one(j, [&](int i) { p->ref_speed[i] = v; }); }
    bool setRefSpeeds(const double* v) override { return all([&](int j) { p->ref_speed[j] = v[j]; }); }
    bool setRefSpeeds(const int n, const int* joints, const double* v) override {
        return each(n, joints, [&](int k, int j) { p->ref_speed[j] = v[k]; });
    }
    bool setRefAcceleration(int j, double a) override { return one(j, [&](int i) { p->ref_acc[i] = a; }); }
    bool setRefAccelerations(const double* a) override { return all([&](int j) { p->ref_acc[j] = a[j]; }); }
    bool setRefAccelerations(const int n, const int* joints, const double* a) override {
        return each(n, joints, [&](int k, int j) { p->ref_acc[j] = a[k]; });
    }
    bool getRefSpeed(int j, double* v) override { return get(&Part::ref_speed, j, v); }
    bool getRefSpeeds(double* v) override { return get_all(&Part::ref_speed, v); }
    bool getRefSpeeds(const int n, const int* joints, double* v) override {
        return each(n, joints, [&](int k, int j) { v[k] = p->ref_speed[j]; });
    }
    bool getRefAcceleration(int j, double* a) override { return get(&Part::ref_acc, j, a); }
    bool getRefAccelerations(double* a) override { return get_all(&Part::ref_acc, a); }
    bool getRefAccelerations(const int n, const int* joints, double* a) override {
        return each(n, joints, [&](int k, int j) { a[k] = p->ref_acc[j]; });
    }
    bool stop(int j) override { return one(j, [&](int) {}); }
    bool stop() override { return true; }
    bool stop(const int n, const int* joints) override { return each(n, joints, [&](int, int) {}); }
    bool getTargetPosition(const int j, double* ref) override { return get(&Part::ref_pos, j, ref); }
    bool getTargetPositions(double* refs) override { return get_all(&Part::ref_pos, refs); }
    bool getTargetPositions(const int n, const int* joints, double* refs) override {
        return each(n, joints, [&](int k, int j) { refs[k] = p->ref_pos[j]; });
    }
    bool setPosition(int j, double ref) override { return positionMove(j, ref); }
    bool setPositions(const int n, const int* joints, const double* refs) override {
        return positionMove(n, joints, refs);
    }
    bool setPositions(const double* refs) override { return positionMove(refs); }
    bool getRefPosition(const int j, double* ref) override { return get(&Part::ref_pos, j, ref); }
    bool getRefPositions(double* refs) override { return get_all(&Part::ref_pos, refs); }
    bool getRefPositions(const int n, const int* joints, double* refs) override {
        return each(n, joints, [&](int k, int j) { refs[k] = p->ref_pos[j]; });
    }

    // IVelocityControl: required by controlBoard_nws_yarp; the plant has no velocity
    // mode, so a velocity move is refused (the references are only stored).
    bool velocityMove(int, double) override { return false; }
    bool velocityMove(const double*) override { return false; }
    bool velocityMove(const int, const int*, const double*) override { return false; }
    bool getRefVelocity(const int j, double* v) override { return get(&Part::ref_vel, j, v); }
    bool getRefVelocities(double* v) override { return get_all(&Part::ref_vel, v); }
    bool getRefVelocities(const int n, const int* joints, double* v) override {
        return each(n, joints, [&](int k, int j) { v[k] = p->ref_vel[j]; });
    }
};

// The sensor device: F/T sensors or the IMU, depending on what its Sensors holds.
class SensorsDevice : public yarp::dev::DeviceDriver,
                      public yarp::dev::ISixAxisForceTorqueSensors,
                      public yarp::dev::IOrientationSensors,
                      public yarp::dev::IThreeAxisGyroscopes,
                      public yarp::dev::IThreeAxisLinearAccelerometers {
    Sensors* s = nullptr;
    using Lock = std::lock_guard<std::mutex>;

    size_t imu_count() const { return s->imu_name.empty() ? 0 : 1; }
    // Always OK, zeros before the plant's first sample (the Rust side writes it at the
    // first plant state, within one period): YARP 3.5's multipleanalogsensorsserver,
    // on a sensor that is not OK, logs the name of the gyroscope of the same index and
    // crashes on a server without gyroscopes (our F/T servers).
    yarp::dev::MAS_status status(bool exists) const {
        return exists ? yarp::dev::MAS_OK : yarp::dev::MAS_UNKNOWN;
    }
    bool imu_name(size_t i, std::string& name) const {
        if (i >= imu_count()) return false;
        name = s->imu_name;
        return true;
    }
    bool imu_measure(size_t i, const std::array<double, 3>& v, yarp::sig::Vector& out, double& t) const {
        if (i >= imu_count()) return false;
        Lock l(s->m);
        out.resize(3);
        for (size_t k = 0; k < 3; k++) out[k] = v[k];
        t = s->stamp;
        return true;
    }

public:
    bool open(yarp::os::Searchable& config) override {
        int idx = config.check("wbc_sensors") ? config.find("wbc_sensors").asInt32() : -1;
        Lock l(g_registry_m);
        if (idx < 0 || idx >= static_cast<int>(g_sensors.size())) {
            yError("wbc_sensors: opened without a valid wbc_sensors index (only wbc-yarp robot creates it)");
            return false;
        }
        s = g_sensors[idx];
        return true;
    }
    bool close() override { return true; }

    size_t getNrOfSixAxisForceTorqueSensors() const override { return s->ft_names.size(); }
    yarp::dev::MAS_status getSixAxisForceTorqueSensorStatus(size_t i) const override {
        return status(i < s->ft_names.size());
    }
    bool getSixAxisForceTorqueSensorName(size_t i, std::string& name) const override {
        if (i >= s->ft_names.size()) return false;
        name = s->ft_names[i];
        return true;
    }
    bool getSixAxisForceTorqueSensorFrameName(size_t i, std::string& name) const override {
        return getSixAxisForceTorqueSensorName(i, name);
    }
    bool getSixAxisForceTorqueSensorMeasure(size_t i, yarp::sig::Vector& out, double& t) const override {
        if (i >= s->ft_names.size()) return false;
        Lock l(s->m);
        out.resize(6);
        for (size_t k = 0; k < 6; k++) out[k] = s->ft[i][k];
        t = s->stamp;
        return true;
    }

    size_t getNrOfOrientationSensors() const override { return imu_count(); }
    yarp::dev::MAS_status getOrientationSensorStatus(size_t i) const override { return status(i < imu_count()); }
    bool getOrientationSensorName(size_t i, std::string& n) const override { return imu_name(i, n); }
    bool getOrientationSensorFrameName(size_t i, std::string& n) const override { return imu_name(i, n); }
    bool getOrientationSensorMeasureAsRollPitchYaw(size_t i, yarp::sig::Vector& out, double& t) const override {
        return imu_measure(i, s->rpy, out, t);
    }
    size_t getNrOfThreeAxisGyroscopes() const override { return imu_count(); }
    yarp::dev::MAS_status getThreeAxisGyroscopeStatus(size_t i) const override { return status(i < imu_count()); }
    bool getThreeAxisGyroscopeName(size_t i, std::string& n) const override { return imu_name(i, n); }
    bool getThreeAxisGyroscopeFrameName(size_t i, std::string& n) const override { return imu_name(i, n); }
    bool getThreeAxisGyroscopeMeasure(size_t i, yarp::sig::Vector& out, double& t) const override {
        return imu_measure(i, s->gyro, out, t);
    }
    size_t getNrOfThreeAxisLinearAccelerometers() const override { return imu_count(); }
    yarp::dev::MAS_status getThreeAxisLinearAccelerometerStatus(size_t i) const override {
        return status(i < imu_count());
    }
    bool getThreeAxisLinearAccelerometerName(size_t i, std::string& n) const override { return imu_name(i, n); }
    bool getThreeAxisLinearAccelerometerFrameName(size_t i, std::string& n) const override {
        return imu_name(i, n);
    }
    bool getThreeAxisLinearAccelerometerMeasure(size_t i, yarp::sig::Vector& out, double& t) const override {
        return imu_measure(i, s->acc, out, t);
    }
};

void register_devices() {
    static std::once_flag once;
    std::call_once(once, [] {
        yarp::dev::Drivers::factory().add(
            new yarp::dev::DriverCreatorOf<PartDevice>("wbc_part", "controlBoard_nws_yarp", "PartDevice"));
        yarp::dev::Drivers::factory().add(new yarp::dev::DriverCreatorOf<SensorsDevice>(
            "wbc_sensors", "multipleanalogsensorsserver", "SensorsDevice"));
    });
}

}  // namespace

// The whole emulated robot: its parts, sensor servers, and the YARP wrappers serving them.
struct wbcy_robot {
    std::vector<std::unique_ptr<Part>> parts;
    std::vector<std::unique_ptr<Sensors>> sensors;
    std::vector<std::unique_ptr<yarp::dev::PolyDriver>> servers;
};

extern "C" {

// Every torque reference from YARP writes 1 to the eventfd `fd` (-1: none).
void wbcy_robot_set_wake_fd(int fd) { g_wake_fd.store(fd); }

wbcy_robot* wbcy_robot_new(double mode_timeout_s) {
    try {
        register_devices();
        std::lock_guard<std::mutex> l(g_modes.m);
        g_modes.answer_timeout_s = mode_timeout_s;
        return new wbcy_robot();
    } catch (...) {
        return nullptr;
    }
}

// Adds a control board part `name` (`/icub/left_leg`) with `n` joints, its limits (deg),
// and serves it with a controlBoard_nws_yarp of period `period_s`. Returns the part's
// index, or -1 with a message.
int wbcy_robot_add_part(wbcy_robot* r, const char* name, const char* const* joints, int n, const double* lower,
                        const double* upper, double period_s, char* err, size_t errlen) {
    try {
        auto part = std::make_unique<Part>(n);
        part->name = name;
        part->joints.assign(joints, joints + n);
        for (int j = 0; j < n; j++) {
            part->lower[j] = lower[j];
            part->upper[j] = upper[j];
        }
        int idx = 0;
        {
            std::lock_guard<std::mutex> l(g_registry_m);
            idx = static_cast<int>(g_parts.size());
            g_parts.push_back(part.get());
        }
        r->parts.push_back(std::move(part));
        yarp::os::Property opt;
        opt.put("device", "controlBoard_nws_yarp");
        opt.put("subdevice", "wbc_part");
        opt.put("wbc_part", idx);
        opt.put("name", name);
        opt.put("period", period_s);
        auto server = std::make_unique<yarp::dev::PolyDriver>();
        if (!server->open(opt)) {
            put_err(err, errlen,
                    std::string("control board ") + name +
                        ": cannot open a controlBoard_nws_yarp on it (port already taken by another "
                        "robot? see YARP's messages above)");
            return -1;
        }
        r->servers.push_back(std::move(server));
        return static_cast<int>(r->parts.size()) - 1;
    } catch (const std::exception& e) {
        put_err(err, errlen, std::string(name) + ": C++ exception: " + e.what());
    } catch (...) {
        put_err(err, errlen, std::string(name) + ": unknown C++ exception");
    }
    return -1;
}

// Adds a sensor server `name` with F/T sensors `ft_names` (may be 0) and/or the IMU
// `imu_name` (NULL or empty: none), served by a multipleanalogsensorsserver of period
// `period_ms`. Returns its index, or -1 with a message.
int wbcy_robot_add_sensors(wbcy_robot* r, const char* name, const char* const* ft_names, int nft,
                           const char* imu_name, int period_ms, char* err, size_t errlen) {
    try {
        auto s = std::make_unique<Sensors>();
        s->ft_names.assign(ft_names, ft_names + nft);
        s->ft.assign(nft, std::array<double, 6>{});
        if (imu_name != nullptr) s->imu_name = imu_name;
        int idx = 0;
        {
            std::lock_guard<std::mutex> l(g_registry_m);
            idx = static_cast<int>(g_sensors.size());
            g_sensors.push_back(s.get());
        }
        r->sensors.push_back(std::move(s));
        yarp::os::Property opt;
        opt.put("device", "multipleanalogsensorsserver");
        opt.put("subdevice", "wbc_sensors");
        opt.put("wbc_sensors", idx);
        opt.put("name", name);
        opt.put("period", period_ms);
        auto server = std::make_unique<yarp::dev::PolyDriver>();
        if (!server->open(opt)) {
            put_err(err, errlen,
                    std::string("sensor server ") + name +
                        ": cannot open a multipleanalogsensorsserver on it (see YARP's messages above)");
            return -1;
        }
        r->servers.push_back(std::move(server));
        return static_cast<int>(r->sensors.size()) - 1;
    } catch (const std::exception& e) {
        put_err(err, errlen, std::string(name) + ": C++ exception: " + e.what());
    } catch (...) {
        put_err(err, errlen, std::string(name) + ": unknown C++ exception");
    }
    return -1;
}

// Closes the servers (their ports leave the name server) and frees the state.
void wbcy_robot_close(wbcy_robot* r) {
    try {
        if (r == nullptr) return;
        for (auto& s : r->servers) s->close();
        r->servers.clear();
        std::lock_guard<std::mutex> l(g_registry_m);
        g_parts.clear();
        g_sensors.clear();
        delete r;
    } catch (...) {
    }
}

// The plant's latest state of part `k` (deg, deg/s, N·m), its YARP-clock stamp and the
// mode vocabulary to report.
void wbcy_robot_part_set_state(wbcy_robot* r, int k, const double* q, const double* dq, const double* tau,
                               double stamp, int mode) {
    try {
        Part& p = *r->parts.at(k);
        std::lock_guard<std::mutex> l(p.m);
        for (int j = 0; j < p.n; j++) {
            p.q[j] = q[j];
            p.dq[j] = dq[j];
            p.tau[j] = tau[j];
        }
        if (!p.has_state || mode != p.mode) {
            // Position references follow the posture the plant holds from a switch on,
            // so a client reading its target after a switch sees where the robot is.
            for (int j = 0; j < p.n; j++) p.ref_pos[j] = q[j];
        }
        p.stamp = stamp;
        p.mode = mode;
        p.has_state = true;
    } catch (...) {
    }
}

// The torque references of part `k` (N·m), the YARP time they last came and how many
// have come.
void wbcy_robot_part_torques(wbcy_robot* r, int k, double* tau, double* when, unsigned long long* count) {
    try {
        Part& p = *r->parts.at(k);
        std::lock_guard<std::mutex> l(p.m);
        for (int j = 0; j < p.n; j++) tau[j] = p.ref_tau[j];
        *when = p.ref_tau_time;
        *count = p.ref_tau_count;
    } catch (...) {
    }
}

// F/T sensor `i` of server `k` (force N, torque N·m) and the IMU (rpy deg, gyro deg/s,
// accelerometer m/s²; NULL: unchanged), stamped in the YARP clock.
void wbcy_robot_sensors_set(wbcy_robot* r, int k, const double* ft, int nft, const double* rpy,
                            const double* gyro, const double* acc, double stamp) {
    try {
        Sensors& s = *r->sensors.at(k);
        std::lock_guard<std::mutex> l(s.m);
        for (int i = 0; i < nft && i < static_cast<int>(s.ft.size()); i++) {
            for (int c = 0; c < 6; c++) s.ft[i][c] = ft[6 * i + c];
        }
        if (rpy != nullptr && gyro != nullptr && acc != nullptr) {
            for (int c = 0; c < 3; c++) {
                s.rpy[c] = rpy[c];
                s.gyro[c] = gyro[c];
                s.acc[c] = acc[c];
            }
        }
        s.stamp = stamp;
        s.has_data = true;
    } catch (...) {
    }
}

// A mode request from YARP for the Rust side: 1 with its id and vocabulary, 0 when none.
int wbcy_robot_mode_take(unsigned long long* id, int* vocab) {
    try {
        std::lock_guard<std::mutex> l(g_modes.m);
        if (g_modes.pending_id == 0) return 0;
        *id = g_modes.pending_id;
        *vocab = g_modes.pending_vocab;
        g_modes.pending_id = 0;
        return 1;
    } catch (...) {
        return 0;
    }
}

// The plant's answer to request `id` (and every earlier one).
void wbcy_robot_mode_answer(unsigned long long id, int accepted) {
    try {
        {
            std::lock_guard<std::mutex> l(g_modes.m);
            if (id > g_modes.answered_id) {
                g_modes.answered_id = id;
                g_modes.answered_ok = accepted != 0;
            }
        }
        g_modes.cv.notify_all();
    } catch (...) {
    }
}

}  // extern "C"
