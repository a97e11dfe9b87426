// Timing harness for Pinocchio, the counterpart of
// crates/wbc-dynamics/examples/bench_algorithms.rs: same model file, same states (read from
// the file that the Rust example writes), same algorithm names, same measurement scheme.
// Built and run by scripts/bench-vs-pinocchio; see docs/benchmarks.md.
//
// Each line of output is a JSON object: {"algo": NAME, "ns": MEDIAN, "min_ns": MIN,
// "check": SUM}. "check" is a plain sum over the algorithm's result for state 0; the script
// compares it with the Rust side's to prove both compute the same quantity.

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "pinocchio/parsers/urdf.hpp"

#include "pinocchio/algorithm/aba.hpp"
#include "pinocchio/algorithm/center-of-mass.hpp"
#include "pinocchio/algorithm/centroidal.hpp"
#include "pinocchio/algorithm/cholesky.hpp"
#include "pinocchio/algorithm/crba.hpp"
#include "pinocchio/algorithm/frames.hpp"
#include "pinocchio/algorithm/jacobian.hpp"
#include "pinocchio/algorithm/joint-configuration.hpp"
#include "pinocchio/algorithm/kinematics.hpp"
#include "pinocchio/algorithm/rnea.hpp"
#include "pinocchio/multibody.hpp"

namespace pin = pinocchio;

namespace {

const char * const kUsage =
  "usage: bench --model URDF --states FILE [--batches K] [--calls N] [--warmup N] [--frame NAME]\n"
  "\n"
  "Times Pinocchio algorithms on a floating-base URDF model. Every algorithm is called\n"
  "--warmup times, then timed in K batches of N calls that cycle through the states of FILE\n"
  "(written by `bench_algorithms --write-states`); the median and the minimum per-call time\n"
  "over the batches are printed as JSON lines, in nanoseconds.\n"
  "\n"
  "  --model URDF   robot description, loaded with a free-flyer root joint\n"
  "  --states FILE  the states to evaluate (the joint names in it must match the model)\n"
  "  --batches K    number of timed batches (default 101)\n"
  "  --calls N      calls per batch (default 200)\n"
  "  --warmup N     untimed calls before the first batch (default 2000)\n"
  "  --frame NAME   frame of the frame_jacobian benchmark (default l_sole)\n";

struct State
{
  Eigen::VectorXd q, v, a, tau_nv;
};

struct Options
{
  std::string model, states, frame = "l_sole";
  long batches = 101, calls = 200, warmup = 2000;
};

[[noreturn]] void fail(const std::string & msg)
{
  std::fprintf(stderr, "bench: error: %s\n", msg.c_str());
  std::exit(2);
}

long parse_count(const std::string & flag, const char * text)
{
  char * end = nullptr;
  const long n = std::strtol(text, &end, 10);
  if (end == text || *end != '\0' || n <= 0)
    fail(flag + " needs a positive integer, got `" + text + "`");
  return n;
}

Options parse_args(int argc, char ** argv)
{
  Options o;
  for (int i = 1; i < argc; ++i)
  {
    const std::string arg = argv[i];
    if (arg == "-h" || arg == "--help")
    {
      std::fputs(kUsage, stdout);
      std::exit(0);
    }
    if (i + 1 >= argc)
      fail("`" + arg + "` needs a value (see --help)");
    const char * val = argv[++i];
    if (arg == "--model")
      o.model = val;
    else if (arg == "--states")
      o.states = val;
    else if (arg == "--frame")
      o.frame = val;
    else if (arg == "--batches")
      o.batches = parse_count(arg, val);
    else if (arg == "--calls")
      o.calls = parse_count(arg, val);
    else if (arg == "--warmup")
      o.warmup = parse_count(arg, val);
    else
      fail("unknown option `" + arg + "` (see --help)");
  }
  if (o.model.empty() || o.states.empty())
    fail("--model and --states are required (see --help)");
  return o;
}

// Reads one labelled line `LABEL x1 x2 ...` with exactly `n` numbers.
Eigen::VectorXd read_vector(
  std::istream & in, const std::string & path, long & line_no, const std::string & label, long n)
{
  std::string line;
  if (!std::getline(in, line))
    fail(path + ":" + std::to_string(line_no + 1) + ": expected `" + label + "`, file ends");
  ++line_no;
  std::istringstream ls(line);
  std::string got;
  ls >> got;
  if (got != label)
    fail(path + ":" + std::to_string(line_no) + ": expected `" + label + "`, found `" + got + "`");
  Eigen::VectorXd x(n);
  for (long k = 0; k < n; ++k)
    if (!(ls >> x[k]))
      fail(
        path + ":" + std::to_string(line_no) + ": `" + label + "` needs " + std::to_string(n)
        + " numbers, entry " + std::to_string(k) + " is missing or not a number");
  std::string extra;
  if (ls >> extra)
    fail(path + ":" + std::to_string(line_no) + ": `" + label + "` has more than " + std::to_string(n) + " numbers");
  return x;
}

// The format is documented in bench_algorithms.rs (`write_states`).
std::vector<State> read_states(const std::string & path, const pin::Model & model)
{
  std::ifstream in(path);
  if (!in)
    fail("cannot open states file " + path);
  long line_no = 0;
  std::string line;
  while (std::getline(in, line))
  {
    ++line_no;
    if (!line.empty() && line[0] != '#')
      break;
  }
  std::istringstream hs(line);
  std::string tag;
  long nstates = 0, nq = 0, nv = 0, nj = 0;
  hs >> tag >> nstates >> nq >> nv >> nj;
  if (tag != "states" || !hs || nstates <= 0)
    fail(path + ":" + std::to_string(line_no) + ": expected `states COUNT NQ NV NJOINTS`");
  if (nq != model.nq || nv != model.nv)
    fail(
      path + ":" + std::to_string(line_no) + ": states have nq " + std::to_string(nq) + ", nv "
      + std::to_string(nv) + "; the model has nq " + std::to_string(model.nq) + ", nv "
      + std::to_string(model.nv));
  if (!std::getline(in, line))
    fail(path + ": the joint names line is missing");
  ++line_no;
  std::istringstream js(line);
  js >> tag;
  if (tag != "joints")
    fail(path + ":" + std::to_string(line_no) + ": expected `joints NAME...`");
  // Joint 0 is the universe and joint 1 the free flyer; the states carry the others.
  if (model.njoints - 2 != nj)
    fail(
      path + ":" + std::to_string(line_no) + ": " + std::to_string(nj) + " joints in the states, "
      + std::to_string(model.njoints - 2) + " actuated joints in the model");
  for (long j = 0; j < nj; ++j)
  {
    std::string name;
    js >> name;
    if (name != model.names[j + 2])
      fail(
        path + ":" + std::to_string(line_no) + ": joint " + std::to_string(j) + " is `" + name
        + "` in the states but `" + model.names[j + 2] + "` in Pinocchio's model");
  }
  std::vector<State> states;
  for (long s = 0; s < nstates; ++s)
  {
    State st;
    st.q = read_vector(in, path, line_no, "q", nq);
    st.v = read_vector(in, path, line_no, "v", nv);
    st.a = read_vector(in, path, line_no, "a", nv);
    const Eigen::VectorXd tau = read_vector(in, path, line_no, "tau", nj);
    st.tau_nv = Eigen::VectorXd::Zero(nv);
    st.tau_nv.tail(nj) = tau;
    states.push_back(st);
  }
  return states;
}

struct Timing
{
  double median_ns, min_ns;
};

Timing time_calls(const Options & o, const std::vector<State> & states, const std::function<void(const State &)> & f)
{
  const std::size_t ns = states.size();
  for (long k = 0; k < o.warmup; ++k)
    f(states[static_cast<std::size_t>(k) % ns]);
  std::vector<double> per_call;
  per_call.reserve(static_cast<std::size_t>(o.batches));
  for (long b = 0; b < o.batches; ++b)
  {
    const auto t0 = std::chrono::steady_clock::now();
    for (long k = 0; k < o.calls; ++k)
      f(states[static_cast<std::size_t>(k) % ns]);
    const auto t1 = std::chrono::steady_clock::now();
    per_call.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / double(o.calls));
  }
  std::sort(per_call.begin(), per_call.end());
  return {per_call[per_call.size() / 2], per_call.front()};
}

double sum_placements(const pin::Data & data)
{
  double s = 0;
  for (std::size_t i = 1; i < data.oMi.size(); ++i)
    s += data.oMi[i].rotation().sum() + data.oMi[i].translation().sum();
  return s;
}

} // namespace

int main(int argc, char ** argv)
{
  const Options opt = parse_args(argc, argv);
  pin::Model model;
  try
  {
    pin::urdf::buildModel(opt.model, pin::JointModelFreeFlyer(), model);
  }
  catch (const std::exception & e)
  {
    fail("cannot load " + opt.model + ": " + e.what());
  }
  if (!model.existFrame(opt.frame))
    fail("frame `" + opt.frame + "` is not in " + opt.model);
  const pin::FrameIndex frame = model.getFrameId(opt.frame);
  const std::vector<State> states = read_states(opt.states, model);

  pin::Data data(model);
  Eigen::Matrix<double, 6, Eigen::Dynamic> frame_j = Eigen::Matrix<double, 6, Eigen::Dynamic>::Zero(6, model.nv);
  Eigen::VectorXd ddq(model.nv), dagv(6);
  const Eigen::VectorXd zero_nv = Eigen::VectorXd::Zero(model.nv);

  struct Algo
  {
    const char * name;
    std::function<void(const State &)> run;
    std::function<double()> check;
  };
  // The names, and what each stands for on the wbc side, are listed in docs/benchmarks.md.
  const std::vector<Algo> algos = {
    {"fk", [&](const State & s) { pin::forwardKinematics(model, data, s.q); },
     [&] { return sum_placements(data); }},
    {"jacobians_all", [&](const State & s) { pin::computeJointJacobians(model, data, s.q); },
     [&] { return data.J.sum(); }},
    {"fk_v", [&](const State & s) { pin::forwardKinematics(model, data, s.q, s.v); },
     [&] {
       double x = 0;
       for (std::size_t i = 1; i < data.v.size(); ++i)
         x += data.v[i].toVector().sum();
       return x;
     }},
    {"crba", [&](const State & s) { pin::crba(model, data, s.q, pin::Convention::WORLD); },
     [&] { return data.M.triangularView<Eigen::Upper>().toDenseMatrix().sum(); }},
    {"crba_local", [&](const State & s) { pin::crba(model, data, s.q, pin::Convention::LOCAL); },
     [&] { return data.M.triangularView<Eigen::Upper>().toDenseMatrix().sum(); }},
    {"rnea", [&](const State & s) { pin::rnea(model, data, s.q, s.v, s.a); },
     [&] { return data.tau.sum(); }},
    {"nle", [&](const State & s) { pin::nonLinearEffects(model, data, s.q, s.v); },
     [&] { return data.nle.sum(); }},
    {"gravity", [&](const State & s) { pin::computeGeneralizedGravity(model, data, s.q); },
     [&] { return data.g.sum(); }},
    {"ccrba", [&](const State & s) { pin::ccrba(model, data, s.q, s.v); },
     [&] { return data.Ag.sum() + data.hg.toVector().sum(); }},
    // A_g and Ȧ_g ν, the pair a momentum controller needs, by Pinocchio's one-pass route.
    {"centroidal_bias",
     [&](const State & s) {
       pin::dccrba(model, data, s.q, s.v);
       dagv.noalias() = data.dAg * s.v;
     },
     [&] { return dagv.sum(); }},
    // Ȧ_g ν alone (a = 0), without A_g.
    {"centroidal_bias_noag",
     [&](const State & s) { pin::computeCentroidalMomentumTimeVariation(model, data, s.q, s.v, zero_nv); },
     [&] { return data.dhg.toVector().sum(); }},
    {"com_jacobian", [&](const State & s) { pin::jacobianCenterOfMass(model, data, s.q, false); },
     [&] { return data.Jcom.sum(); }},
    // Extraction only: the joint Jacobians of state 0 are computed once, before timing.
    {"frame_jacobian",
     [&](const State &) { pin::getFrameJacobian(model, data, frame, pin::LOCAL_WORLD_ALIGNED, frame_j); },
     [&] { return frame_j.sum(); }},
    {"aba", [&](const State & s) { pin::aba(model, data, s.q, s.v, s.tau_nv); },
     [&] { return data.ddq.sum(); }},
    // The method wbc uses: CRBA, bias forces, then Pinocchio's tree-sparse Cholesky.
    {"fd_cholesky",
     [&](const State & s) {
       pin::crba(model, data, s.q, pin::Convention::WORLD);
       pin::nonLinearEffects(model, data, s.q, s.v);
       pin::cholesky::decompose(model, data);
       ddq = s.tau_nv - data.nle;
       pin::cholesky::solve(model, data, ddq);
     },
     [&] { return ddq.sum(); }},
  };

  std::printf(
    "{\"impl\": \"pinocchio\", \"version\": \"%s\", \"nq\": %d, \"nv\": %d, \"states\": %zu, "
    "\"batches\": %ld, \"calls\": %ld}\n",
    PINOCCHIO_VERSION, model.nq, model.nv, states.size(), opt.batches, opt.calls);
  for (const Algo & algo : algos)
  {
    if (std::string(algo.name) == "frame_jacobian")
      pin::computeJointJacobians(model, data, states[0].q);
    const Timing t = time_calls(opt, states, algo.run);
    // The check is taken on state 0 after the timing, so that it cannot be hoisted away.
    if (std::string(algo.name) == "frame_jacobian")
      pin::computeJointJacobians(model, data, states[0].q);
    algo.run(states[0]);
    std::printf(
      "{\"algo\": \"%s\", \"ns\": %.2f, \"min_ns\": %.2f, \"check\": %.17g}\n", algo.name, t.median_ns, t.min_ns,
      algo.check());
    std::fflush(stdout);
  }
  return 0;
}
