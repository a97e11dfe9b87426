// The C++ side of wbc-yarp: a plain `extern "C"` API over yarp::dev, for the Rust bridge.
//
// Why a shim: YARP's own C API is unmaintained and no Rust crate for YARP exists, so the
// bridge talks to YARP through the few yarp::dev interfaces it needs, wrapped here in
// functions that take and return plain arrays. Every function returns 1 on success and 0
// on failure, and writes a message into `err` (NUL-terminated, truncated to `errlen`)
// that names the port, board or joint involved; nothing here throws across the C
// boundary (every entry point catches).
//
// Units are YARP's (deg, deg/s, N·m, seconds of yarp::os::Time); the Rust side converts.

#include <yarp/dev/IAxisInfo.h>
#include <yarp/dev/IControlLimits.h>
#include <yarp/dev/IControlMode.h>
#include <yarp/dev/IEncodersTimed.h>
#include <yarp/dev/IPositionControl.h>
#include <yarp/dev/ITorqueControl.h>
#include <yarp/dev/MultipleAnalogSensorsInterfaces.h>
#include <yarp/dev/PolyDriver.h>
#include <yarp/dev/impl/jointData.h>
#include <yarp/os/BufferedPort.h>
#include <yarp/os/Bottle.h>
#include <yarp/os/Log.h>
#include <yarp/os/Network.h>
#include <yarp/os/Property.h>
#include <yarp/os/Stamp.h>
#include <yarp/os/Time.h>
#include <yarp/os/Value.h>
#include <yarp/sig/Vector.h>

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <exception>
#include <limits>
#include <mutex>
#include <ctime>
#include <string>
#include <vector>

namespace {

void set_err(char* err, size_t errlen, const std::string& msg) {
    if (err == nullptr || errlen == 0) {
        return;
    }
    std::snprintf(err, errlen, "%s", msg.c_str());
}

// Runs `f`, turning a C++ exception into an error return: unwinding into Rust is
// undefined behaviour.
template <typename F>
int guarded(char* err, size_t errlen, const char* what, F f) {
    try {
        return f() ? 1 : 0;
    } catch (const std::exception& e) {
        set_err(err, errlen, std::string(what) + ": C++ exception: " + e.what());
    } catch (...) {
        set_err(err, errlen, std::string(what) + ": unknown C++ exception");
    }
    return 0;
}

yarp::os::Network* g_network = nullptr;

// `(a b c)` as the single Value YARP's device options expect for a list.
yarp::os::Value string_list(const std::vector<std::string>& items) {
    yarp::os::Bottle b;
    yarp::os::Bottle& l = b.addList();
    for (const auto& s : items) {
        l.addString(s);
    }
    return b.get(0);
}

}  // namespace

struct wbcy_board {
    yarp::dev::PolyDriver driver;
    std::vector<std::string> remotes;
    int n = 0;
    yarp::dev::IEncodersTimed* enc = nullptr;
    yarp::dev::ITorqueControl* trq = nullptr;
    yarp::dev::IControlMode* mode = nullptr;
    yarp::dev::IPositionControl* pos = nullptr;
    yarp::dev::IControlLimits* lim = nullptr;
    std::vector<int> modes;  // reused by set_mode
};

// One board's `stateExt:o` read whole: a `jointData` message holds one sample of every
// axis (positions, speeds, torques), which the remote board's per-quantity getters cannot
// give together (each answers from the latest message, so a message arriving between two
// calls mixes two samples). Taken in the port's own thread the moment it arrives (a
// callback), kept under a mutex, and announced on `wake_fd` (an eventfd the bridge's loop
// waits on), so that a sample does not wait for the bridge's next poll.
struct wbcy_state : yarp::os::BufferedPort<yarp::dev::impl::jointData> {
    std::string remote;
    size_t axes = 0;
    int wake_fd = -1;
    std::mutex m;
    bool have = false;          // a whole message has been kept
    std::string bad;            // why the last message was refused ("" when it was not)
    std::vector<double> q, dq, tau;
    std::vector<int> modes;     // VOCAB_CM_* of each axis
    bool have_modes = false;    // the last message carried the control modes
    double stamp = 0.0;         // the message's envelope (YARP clock, s), 0 without one
    double arrival = 0.0;       // yarp::os::Time::now() when it arrived
    uint64_t arrival_ns = 0;    // CLOCK_MONOTONIC ns when its stamp first arrived

    using yarp::os::BufferedPort<yarp::dev::impl::jointData>::onRead;
    void onRead(yarp::dev::impl::jointData& msg) override {
        yarp::os::Stamp env;
        const double t = getEnvelope(env) && env.isValid() ? env.getTime() : 0.0;
        timespec ts{};
        clock_gettime(CLOCK_MONOTONIC, &ts);
        const uint64_t now_ns = static_cast<uint64_t>(ts.tv_sec) * 1000000000ull + static_cast<uint64_t>(ts.tv_nsec);
        bool fresh = false;
        {
            std::lock_guard<std::mutex> l(m);
            if (!msg.jointPosition_isValid || !msg.jointVelocity_isValid || !msg.torque_isValid) {
                bad = std::string("its stateExt:o message lacks ") +
                      (!msg.jointPosition_isValid ? "positions" : !msg.jointVelocity_isValid ? "speeds" : "torques");
                return;
            }
            if (msg.jointPosition.size() != axes || msg.jointVelocity.size() != axes || msg.torque.size() != axes) {
                bad = "its stateExt:o message has " + std::to_string(msg.jointPosition.size()) + " positions, " +
                      std::to_string(msg.jointVelocity.size()) + " speeds, " + std::to_string(msg.torque.size()) +
                      " torques for " + std::to_string(axes) + " axes";
                return;
            }
            for (size_t j = 0; j < axes; j++) {
                q[j] = msg.jointPosition[j];
                dq[j] = msg.jointVelocity[j];
                tau[j] = msg.torque[j];
            }
            have_modes = msg.controlMode_isValid && msg.controlMode.size() == axes;
            for (size_t j = 0; have_modes && j < axes; j++) {
                modes[j] = msg.controlMode[j];
            }
            // A server sends the device's latest sample every period, new or not (the
            // iCub's at 10 ms, the emulated robot's at 2 ms): a repeat keeps the stream
            // alive (`arrival`) but is not a new sample, so it neither moves the
            // sample's arrival (the bridge's latency counts from the first copy) nor
            // wakes the bridge (five boards at 2 ms would wake it 2500 times a second).
            fresh = t == 0.0 || t != stamp || !have;
            stamp = t;
            arrival = yarp::os::Time::now();
            if (fresh) {
                arrival_ns = now_ns;
            }
            have = true;
            bad.clear();
        }
        if (fresh && wake_fd >= 0) {
            const uint64_t one = 1;
            // An eventfd counter: a full one (2^64 − 2 unread wake-ups) cannot happen.
            ssize_t w = ::write(wake_fd, &one, sizeof one);
            (void)w;
        }
    }
};

struct wbcy_sensors {
    yarp::dev::PolyDriver driver;
    std::string remote;
    yarp::dev::ISixAxisForceTorqueSensors* ft = nullptr;
    yarp::dev::IOrientationSensors* orient = nullptr;
    yarp::dev::IThreeAxisGyroscopes* gyro = nullptr;
    yarp::dev::IThreeAxisLinearAccelerometers* acc = nullptr;
    yarp::sig::Vector buf;  // reused by every read
};

extern "C" {

// Initialises YARP's network layer once and checks that a name server answers within
// `timeout_s`. YARP's own log lines go to stderr (the bridge's log).
int wbcy_network_init(double timeout_s, char* err, size_t errlen) {
    return guarded(err, errlen, "YARP network", [&] {
        if (g_network == nullptr) {
            g_network = new yarp::os::Network();
        }
        if (!yarp::os::Network::checkNetwork(timeout_s)) {
            auto contact = yarp::os::Network::getNameServerContact();
            set_err(err, errlen,
                    "no YARP name server answers at " + contact.getHost() + ":" +
                        std::to_string(contact.getPort()) + " (name server " +
                        yarp::os::Network::getNameServerName() +
                        "): start `yarpserver`, or point YARP_CONFIG_HOME at the yarp.conf "
                        "naming it (`yarp conf HOST PORT`)");
            return false;
        }
        return true;
    });
}

void wbcy_network_fini(void) {
    try {
        delete g_network;
    } catch (...) {
    }
    g_network = nullptr;
}

// YARP's clock (seconds; the system clock unless a YARP clock port is configured), in
// which every YARP time stamp is given.
double wbcy_now(void) { return yarp::os::Time::now(); }

// 1 when the port `name` is registered with the name server and answers.
int wbcy_port_exists(const char* name) {
    try {
        return yarp::os::Network::exists(name, true) ? 1 : 0;
    } catch (...) {
        return 0;
    }
}

// Opens one remote control board on its own, only to list its axis names: the bridge
// checks its configured joints against them (by name) before opening the remapper, so
// that a missing board or joint is reported by name. `names` receives the axis names,
// each followed by NUL, `*count` their number.
int wbcy_board_axes(const char* remote, const char* local, double timeout_s, char* names,
                    size_t names_len, int* count, char* err, size_t errlen) {
    return guarded(err, errlen, remote, [&] {
        std::string r(remote);
        if (!yarp::os::Network::exists(r + "/rpc:i", true)) {
            set_err(err, errlen,
                    "control board " + r + ": no port " + r +
                        "/rpc:i on the name server (is the robot's yarprobotinterface or "
                        "yarpdev running, and is the board name right?)");
            return false;
        }
        yarp::os::Property opt;
        opt.put("device", "remote_controlboard");
        opt.put("remote", r);
        opt.put("local", local);
        opt.put("timeout", timeout_s);
        yarp::dev::PolyDriver d(opt);
        if (!d.isValid()) {
            set_err(err, errlen, "control board " + r + ": cannot open a remote_controlboard on it");
            return false;
        }
        yarp::dev::IAxisInfo* info = nullptr;
        yarp::dev::IEncodersTimed* enc = nullptr;
        int n = 0;
        if (!d.view(info) || !d.view(enc) || !enc->getAxes(&n)) {
            set_err(err, errlen, "control board " + r + ": no IAxisInfo/IEncoders or no axis count");
            return false;
        }
        size_t used = 0;
        for (int j = 0; j < n; j++) {
            std::string name;
            if (!info->getAxisName(j, name)) {
                set_err(err, errlen, "control board " + r + ": cannot read the name of axis " + std::to_string(j));
                return false;
            }
            if (used + name.size() + 1 > names_len) {
                set_err(err, errlen, "control board " + r + ": axis names longer than the buffer");
                return false;
            }
            std::memcpy(names + used, name.c_str(), name.size() + 1);
            used += name.size() + 1;
        }
        *count = n;
        d.close();
        return true;
    });
}

// Opens a remotecontrolboardremapper over `joints` (names, in wbc's order) spread over the
// boards `remotes`; the joint order of every array below is `joints`'.
wbcy_board* wbcy_board_open(const char* const* joints, int n, const char* const* remotes, int nremotes,
                            const char* local_prefix, const char* carrier, double timeout_s, char* err,
                            size_t errlen) {
    wbcy_board* out = nullptr;
    guarded(err, errlen, "remotecontrolboardremapper", [&] {
        auto* b = new wbcy_board();
        std::vector<std::string> names(joints, joints + n);
        b->remotes.assign(remotes, remotes + nremotes);
        yarp::os::Property opt;
        opt.put("device", "remotecontrolboardremapper");
        opt.put("axesNames", string_list(names));
        opt.put("remoteControlBoards", string_list(b->remotes));
        opt.put("localPortPrefix", local_prefix);
        yarp::os::Property& rcb = opt.addGroup("REMOTE_CONTROLBOARD_OPTIONS");
        rcb.put("carrier", carrier);
        rcb.put("timeout", timeout_s);
        if (!b->driver.open(opt)) {
            std::string list;
            for (const auto& r : b->remotes) {
                list += (list.empty() ? "" : ", ") + r;
            }
            set_err(err, errlen, "cannot open a remotecontrolboardremapper over the boards " + list +
                                     " (see YARP's messages above)");
            delete b;
            return false;
        }
        if (!b->driver.view(b->enc) || !b->driver.view(b->trq) || !b->driver.view(b->mode) ||
            !b->driver.view(b->pos) || !b->driver.view(b->lim)) {
            set_err(err, errlen, "the remapper lacks IEncodersTimed, ITorqueControl, IControlMode, "
                                 "IPositionControl or IControlLimits");
            delete b;
            return false;
        }
        int axes = 0;
        if (!b->enc->getAxes(&axes) || axes != n) {
            set_err(err, errlen, "the remapper has " + std::to_string(axes) + " axes, " + std::to_string(n) +
                                     " joints were asked for");
            delete b;
            return false;
        }
        b->n = n;
        b->modes.assign(n, 0);
        out = b;
        return true;
    });
    return out;
}

void wbcy_board_close(wbcy_board* b) {
    try {
        if (b != nullptr) {
            b->driver.close();
        }
        delete b;
    } catch (...) {
    }
}

// The first remote board whose state port is gone from the name server, into `out`
// (empty when all are there): after a failed read, it says which board was lost.
void wbcy_board_missing(wbcy_board* b, char* out, size_t outlen) {
    set_err(out, outlen, "");
    try {
        for (const auto& r : b->remotes) {
            if (!yarp::os::Network::exists(r + "/rpc:i", true)) {
                set_err(out, outlen, r);
                return;
            }
        }
    } catch (...) {
    }
}

// Position limits (deg); a joint whose limits cannot be read gets NaN in both (the
// fake boards have none), and `*missing` counts them.
int wbcy_board_limits(wbcy_board* b, double* lower, double* upper, int* missing, char* err, size_t errlen) {
    return guarded(err, errlen, "joint limits", [&] {
        *missing = 0;
        for (int j = 0; j < b->n; j++) {
            if (!b->lim->getLimits(j, &lower[j], &upper[j])) {
                lower[j] = upper[j] = std::numeric_limits<double>::quiet_NaN();
                ++*missing;
            }
        }
        return true;
    });
}

// Opens a reader of board `remote`'s `stateExt:o` on the local port `local`, connected
// with `carrier`; `axes` is the board's axis count (every message must have it). Each
// message that arrives adds 1 to the eventfd `wake_fd` (none when negative).
wbcy_state* wbcy_state_open(const char* remote, const char* local, const char* carrier, int axes, int wake_fd,
                            char* err, size_t errlen) {
    wbcy_state* out = nullptr;
    guarded(err, errlen, "stateExt reader", [&] {
        auto* s = new wbcy_state();
        s->remote = remote;
        s->axes = static_cast<size_t>(axes);
        s->wake_fd = wake_fd;
        s->q.assign(s->axes, 0.0);
        s->dq.assign(s->axes, 0.0);
        s->tau.assign(s->axes, 0.0);
        s->modes.assign(s->axes, 0);
        // Only the newest message matters: an older one is a state the robot has left.
        s->setStrict(false);
        s->useCallback();
        if (!s->open(local)) {
            set_err(err, errlen, std::string("control board ") + remote + ": cannot open the local port " + local);
            delete s;
            return false;
        }
        const std::string from = s->remote + "/stateExt:o";
        if (!yarp::os::Network::connect(from, local, carrier, true)) {
            set_err(err, errlen, "control board " + s->remote + ": cannot connect " + from + " to " + local +
                                     " with carrier " + carrier);
            s->close();
            delete s;
            return false;
        }
        out = s;
        return true;
    });
    return out;
}

void wbcy_state_close(wbcy_state* s) {
    try {
        if (s != nullptr) {
            // Stops the callback thread before the object goes.
            s->disableCallback();
            s->close();
        }
        delete s;
    } catch (...) {
    }
}

// The newest whole message of the board: positions (deg), speeds (deg/s) and torques
// (N·m) of its axes in the board's order, its envelope stamp (`*stamp`, YARP clock s, 0
// when the board sends none), `*age` (s since it arrived) and `*arrival_ns`
// (CLOCK_MONOTONIC ns when it arrived). Fails before the first message, or when the
// latest message was refused (without positions, speeds or torques, or of another size:
// named in `err`).
int wbcy_state_read(wbcy_state* s, double* q, double* dq, double* tau, double* stamp, double* age,
                    unsigned long long* arrival_ns, char* err, size_t errlen) {
    return guarded(err, errlen, "stateExt read", [&] {
        std::lock_guard<std::mutex> l(s->m);
        if (!s->bad.empty()) {
            set_err(err, errlen, "control board " + s->remote + ": " + s->bad);
            return false;
        }
        if (!s->have) {
            set_err(err, errlen, "control board " + s->remote + ": no message on its stateExt:o yet");
            return false;
        }
        std::memcpy(q, s->q.data(), s->axes * sizeof(double));
        std::memcpy(dq, s->dq.data(), s->axes * sizeof(double));
        std::memcpy(tau, s->tau.data(), s->axes * sizeof(double));
        *stamp = s->stamp;
        *age = yarp::os::Time::now() - s->arrival;
        *arrival_ns = s->arrival_ns;
        return true;
    });
}

// The control modes (VOCAB_CM_*) of the board's axes in the newest message; fails when
// it carried none.
int wbcy_state_modes(wbcy_state* s, int* modes, char* err, size_t errlen) {
    return guarded(err, errlen, "stateExt modes", [&] {
        std::lock_guard<std::mutex> l(s->m);
        if (!s->have || !s->have_modes) {
            set_err(err, errlen, "control board " + s->remote + ": its stateExt:o message carries no control modes");
            return false;
        }
        std::memcpy(modes, s->modes.data(), s->axes * sizeof(int));
        return true;
    });
}

// Disconnects the remapper's own stream of board `remote` (`remote/stateExt:o` to the
// remote_controlboard's `{local_prefix}{remote}/stateExt:i`): the bridge reads every
// board's state itself (wbcy_state), and a second copy of each 500 Hz stream cost this
// machine a third of a core in the bridge and as much on the robot's side. The remapper
// keeps its rpc and command ports (modes, torque and position references, limits); its
// state getters are not used after this. 1 when the connection was there and is gone.
int wbcy_board_drop_stream(const char* remote, const char* local_prefix) {
    try {
        const std::string from = std::string(remote) + "/stateExt:o";
        const std::string to = std::string(local_prefix) + remote + "/stateExt:i";
        return yarp::os::Network::disconnect(from, to, true) ? 1 : 0;
    } catch (...) {
        return 0;
    }
}

// Sets every joint to the YARP control mode `vocab` (VOCAB_CM_*).
int wbcy_board_set_modes(wbcy_board* b, int vocab, char* err, size_t errlen) {
    return guarded(err, errlen, "setControlModes", [&] {
        for (auto& m : b->modes) {
            m = vocab;
        }
        if (!b->mode->setControlModes(b->modes.data())) {
            set_err(err, errlen, "setControlModes failed");
            return false;
        }
        return true;
    });
}

// Torque references (N·m) for every joint. On a remote board they are streamed (the
// command port, no reply): success means sent, not applied.
int wbcy_board_set_torques(wbcy_board* b, const double* tau, char* err, size_t errlen) {
    return guarded(err, errlen, "setRefTorques", [&] {
        if (!b->trq->setRefTorques(tau)) {
            set_err(err, errlen, "setRefTorques failed");
            return false;
        }
        return true;
    });
}

// Position hold: every joint to position mode, then a position move to `q` (deg, the
// positions just read), so the boards hold where the robot is instead of going back to
// an old reference.
int wbcy_board_hold(wbcy_board* b, const double* q, char* err, size_t errlen) {
    return guarded(err, errlen, "position hold", [&] {
        for (auto& m : b->modes) {
            m = VOCAB_CM_POSITION;
        }
        if (!b->mode->setControlModes(b->modes.data())) {
            set_err(err, errlen, "setControlModes(position) failed");
            return false;
        }
        if (!b->pos->positionMove(q)) {
            set_err(err, errlen, "positionMove to the current position failed");
            return false;
        }
        return true;
    });
}

// Opens a multipleanalogsensorsclient on the server `remote` (it reads
// `remote/measures:o`).
wbcy_sensors* wbcy_sensors_open(const char* remote, const char* local, double timeout_s, char* err,
                                size_t errlen) {
    wbcy_sensors* out = nullptr;
    guarded(err, errlen, remote, [&] {
        std::string r(remote);
        if (!yarp::os::Network::exists(r + "/measures:o", true)) {
            set_err(err, errlen, "sensor server " + r + ": no port " + r + "/measures:o on the name server");
            return false;
        }
        auto* s = new wbcy_sensors();
        s->remote = r;
        yarp::os::Property opt;
        opt.put("device", "multipleanalogsensorsclient");
        opt.put("remote", r);
        opt.put("local", local);
        opt.put("timeout", timeout_s);
        opt.put("carrier", "fast_tcp");
        if (!s->driver.open(opt)) {
            set_err(err, errlen, "sensor server " + r + ": cannot open a multipleanalogsensorsclient on it");
            delete s;
            return false;
        }
        s->driver.view(s->ft);
        s->driver.view(s->orient);
        s->driver.view(s->gyro);
        s->driver.view(s->acc);
        s->buf.resize(6);
        out = s;
        return true;
    });
    return out;
}

void wbcy_sensors_close(wbcy_sensors* s) {
    try {
        if (s != nullptr) {
            s->driver.close();
        }
        delete s;
    } catch (...) {
    }
}

// Sensor kinds of the functions below.
enum { WBCY_FT = 0, WBCY_ORIENTATION = 1, WBCY_GYRO = 2, WBCY_ACCELEROMETER = 3 };

// The number of sensors of `kind` the server has (0 when it has no such interface).
int wbcy_sensors_count(wbcy_sensors* s, int kind) {
    try {
        switch (kind) {
        case WBCY_FT: return s->ft ? static_cast<int>(s->ft->getNrOfSixAxisForceTorqueSensors()) : 0;
        case WBCY_ORIENTATION: return s->orient ? static_cast<int>(s->orient->getNrOfOrientationSensors()) : 0;
        case WBCY_GYRO: return s->gyro ? static_cast<int>(s->gyro->getNrOfThreeAxisGyroscopes()) : 0;
        case WBCY_ACCELEROMETER:
            return s->acc ? static_cast<int>(s->acc->getNrOfThreeAxisLinearAccelerometers()) : 0;
        default: return 0;
        }
    } catch (...) {
        return 0;
    }
}

int wbcy_sensors_name(wbcy_sensors* s, int kind, int index, char* out, size_t outlen) {
    return guarded(out, outlen, "sensor name", [&] {
        std::string name;
        bool ok = false;
        size_t i = static_cast<size_t>(index);
        switch (kind) {
        case WBCY_FT: ok = s->ft && s->ft->getSixAxisForceTorqueSensorName(i, name); break;
        case WBCY_ORIENTATION: ok = s->orient && s->orient->getOrientationSensorName(i, name); break;
        case WBCY_GYRO: ok = s->gyro && s->gyro->getThreeAxisGyroscopeName(i, name); break;
        case WBCY_ACCELEROMETER: ok = s->acc && s->acc->getThreeAxisLinearAccelerometerName(i, name); break;
        default: break;
        }
        set_err(out, outlen, ok ? name : std::string());
        return ok;
    });
}

// One measure: 6 values for F/T (N, N·m), roll-pitch-yaw (deg) for orientation, 3 for
// gyroscopes (deg/s) and accelerometers (m/s²); `*stamp` in YARP's clock (s).
int wbcy_sensors_read(wbcy_sensors* s, int kind, int index, double* out, double* stamp, char* err,
                      size_t errlen) {
    return guarded(err, errlen, s->remote.c_str(), [&] {
        size_t i = static_cast<size_t>(index);
        bool ok = false;
        size_t len = 3;
        switch (kind) {
        case WBCY_FT:
            s->buf.resize(6);
            len = 6;
            ok = s->ft && s->ft->getSixAxisForceTorqueSensorMeasure(i, s->buf, *stamp);
            break;
        case WBCY_ORIENTATION:
            s->buf.resize(3);
            ok = s->orient && s->orient->getOrientationSensorMeasureAsRollPitchYaw(i, s->buf, *stamp);
            break;
        case WBCY_GYRO:
            s->buf.resize(3);
            ok = s->gyro && s->gyro->getThreeAxisGyroscopeMeasure(i, s->buf, *stamp);
            break;
        case WBCY_ACCELEROMETER:
            s->buf.resize(3);
            ok = s->acc && s->acc->getThreeAxisLinearAccelerometerMeasure(i, s->buf, *stamp);
            break;
        default: break;
        }
        if (!ok || s->buf.size() < len) {
            set_err(err, errlen, "sensor server " + s->remote + ": no recent measure of sensor " +
                                     std::to_string(index));
            return false;
        }
        for (size_t k = 0; k < len; k++) {
            out[k] = s->buf[k];
        }
        return true;
    });
}

}  // extern "C"
