/* Generated mass_matrix + bias_forces vs Pinocchio's crba + rnea, timed in one native program.
 * Built and run by bench/pinocchio.py (see there for the compile command).
 *
 * usage: pinocchio_harness URDF STATES check
 *        pinocchio_harness URDF STATES time SAMPLES TARGET_NS
 *
 * STATES (text): "NJ N" on the first line, then the NJ joint names in our order (the order of q's
 * joint part), then N states, each q (7 + NJ numbers: base position, quaternion x y z w, joint
 * positions) followed by v (6 + NJ numbers, base velocities in the base frame, then joints).
 *
 * Pinocchio gets the URDF with a free-flyer root joint (buildModel(path, JointModelFreeFlyer(),
 * model)); its joints are mapped to ours by name (a continuous joint's angle becomes its (cos, sin)).
 * Every state is converted once, before any timing, for both sides: the generated functions get
 * their input structs, Pinocchio its q and v vectors.
 *
 * One call of each side is one state: the generated RG_MASS() then RG_BIAS() (<model>_mass_matrix,
 * <model>_bias_forces); Pinocchio crba(model, data, q) then rnea(model, data, q, v, 0), its
 * templates instantiated here, with this file's flags. The statistic is the one of
 * bench/harness.c.jinja: calls run in batches cycling through the states, the batch size is doubled
 * until a batch lasts TARGET_NS, then SAMPLES batches are timed (CLOCK_MONOTONIC) and each sample is
 * the mean ns per call of its batch. The two sides' samples alternate, so drifts hit both alike.
 *
 * Both modes first evaluate every state on both sides and compare them, M in full (Pinocchio's crba
 * fills the upper triangle: the lower one is copied from it for the comparison only) and b, as the
 * worst over the states of max|ours - pinocchio| / max|pinocchio| per output. "check" also prints
 * Pinocchio's values in our order; "time" prints the samples. The output is one JSON object. */
#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <fstream>
#include <string>
#include <vector>

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/parsers/urdf.hpp>

/* The generated functions' C interface, declared from the manifest's ports (double precision):
 * RG_MASS(const {q[RG_NQ]} *, {M[RG_NV][RG_NV]} *) and RG_BIAS(const {q[RG_NQ], v[RG_NV]} *, {b[RG_NV]} *),
 * the same layout as the generated header's structs. Declaring them here keeps this translation
 * unit (the slow one to compile) independent of the generated code, which is only linked in. */
typedef double real;
extern "C" {
typedef struct {
  real q[RG_NQ];
} MassIn;
typedef struct {
  real M[RG_NV][RG_NV];
} MassOut;
typedef struct {
  real q[RG_NQ];
  real v[RG_NV];
} BiasIn;
typedef struct {
  real b[RG_NV];
} BiasOut;
int RG_MASS(const MassIn *in, MassOut *out);
int RG_BIAS(const BiasIn *in, BiasOut *out);
}

static const int NQ = RG_NQ;
static const int NV = RG_NV;

struct Problem {
  pinocchio::Model model;
  pinocchio::Data data;
  std::vector<MassIn> mass_in;
  std::vector<BiasIn> bias_in;
  std::vector<Eigen::VectorXd> q, v;
  std::vector<int> perm; /* our v index -> Pinocchio's v index */
  Eigen::VectorXd zero;
};

static MassOut mass_out;
static BiasOut bias_out;
static volatile double sink;

static long long now_ns() {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (long long)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

static void fail(const std::string &msg) {
  std::fprintf(stderr, "pinocchio_harness: %s\n", msg.c_str());
  std::exit(2);
}

static void load(Problem &p, const char *urdf, const char *states) {
  pinocchio::urdf::buildModel(std::string(urdf), pinocchio::JointModelFreeFlyer(), p.model);
  p.data = pinocchio::Data(p.model);
  std::ifstream in(states);
  int nj = 0, n = 0;
  if (!(in >> nj >> n) || nj < 0 || n < 1) fail(std::string("cannot read the header of ") + states);
  if (7 + nj != NQ || 6 + nj != NV)
    fail("the states have " + std::to_string(nj) + " joints, the generated code " + std::to_string(NV - 6));
  if (p.model.nv != NV)
    fail("Pinocchio's model has nv = " + std::to_string(p.model.nv) + ", ours " + std::to_string(NV));
  std::vector<int> q_at(nj), q_len(nj);
  p.perm.resize(NV);
  for (int k = 0; k < 6; ++k) p.perm[k] = k;
  for (int k = 0; k < nj; ++k) {
    std::string name;
    if (!(in >> name)) fail("cannot read joint names");
    if (!p.model.existJointName(name)) fail("Pinocchio's model has no joint '" + name + "'");
    const pinocchio::JointIndex id = p.model.getJointId(name);
    const auto &joint = p.model.joints[id];
    if (joint.nv() != 1 || (joint.nq() != 1 && joint.nq() != 2))
      fail("joint '" + name + "' is not a one-degree-of-freedom joint in Pinocchio");
    p.perm[6 + k] = joint.idx_v();
    q_at[k] = joint.idx_q();
    q_len[k] = joint.nq();
  }
  if (p.model.joints[1].idx_q() != 0 || p.model.joints[1].nq() != 7) fail("Pinocchio's first joint is not the free flyer");
  std::vector<double> row(NQ + NV);
  for (int s = 0; s < n; ++s) {
    for (double &x : row)
      if (!(in >> x)) fail("state " + std::to_string(s) + " is incomplete");
    MassIn mi;
    BiasIn bi;
    Eigen::VectorXd q(p.model.nq), v(p.model.nv);
    for (int i = 0; i < NQ; ++i) mi.q[i] = bi.q[i] = (real)row[i];
    for (int i = 0; i < NV; ++i) bi.v[i] = (real)row[NQ + i];
    for (int i = 0; i < 7; ++i) q[i] = row[i];
    for (int k = 0; k < nj; ++k) {
      const double angle = row[7 + k];
      if (q_len[k] == 2) {
        q[q_at[k]] = std::cos(angle);
        q[q_at[k] + 1] = std::sin(angle);
      } else {
        q[q_at[k]] = angle;
      }
    }
    for (int i = 0; i < NV; ++i) v[p.perm[i]] = row[NQ + i];
    p.mass_in.push_back(mi);
    p.bias_in.push_back(bi);
    p.q.push_back(q);
    p.v.push_back(v);
  }
  p.zero = Eigen::VectorXd::Zero(p.model.nv);
}

/* One state on both sides; Pinocchio's M (symmetrised) and b in our order. */
static int evaluate(Problem &p, size_t s, Eigen::MatrixXd &m_pin, Eigen::VectorXd &b_pin, Eigen::MatrixXd &m_gen,
                    Eigen::VectorXd &b_gen) {
  int status = RG_MASS(&p.mass_in[s], &mass_out) | RG_BIAS(&p.bias_in[s], &bias_out);
  pinocchio::crba(p.model, p.data, p.q[s]);
  pinocchio::rnea(p.model, p.data, p.q[s], p.v[s], p.zero);
  Eigen::MatrixXd full = p.data.M;
  full.triangularView<Eigen::StrictlyLower>() = full.transpose().triangularView<Eigen::StrictlyLower>();
  m_pin.resize(NV, NV);
  b_pin.resize(NV);
  m_gen.resize(NV, NV);
  b_gen.resize(NV);
  for (int i = 0; i < NV; ++i) {
    b_pin[i] = p.data.tau[p.perm[i]];
    b_gen[i] = (double)bias_out.b[i];
    for (int j = 0; j < NV; ++j) {
      m_pin(i, j) = full(p.perm[i], p.perm[j]);
      m_gen(i, j) = (double)mass_out.M[i][j];
    }
  }
  return status;
}

static double rel_diff(const Eigen::MatrixXd &ours, const Eigen::MatrixXd &ref) {
  const double scale = ref.cwiseAbs().maxCoeff();
  const double err = (ours - ref).cwiseAbs().maxCoeff();
  return scale > 0 ? err / scale : err;
}

static double batch_generated(Problem &p, long batch, int *status) {
  const size_t n = p.mass_in.size();
  double acc = 0;
  const long long t0 = now_ns();
  for (long i = 0; i < batch; ++i) {
    const size_t s = (size_t)i % n;
    *status |= RG_MASS(&p.mass_in[s], &mass_out);
    *status |= RG_BIAS(&p.bias_in[s], &bias_out);
    acc += (double)mass_out.M[0][0] + (double)bias_out.b[0];
  }
  const long long t1 = now_ns();
  sink = acc;
  return (double)(t1 - t0) / (double)batch;
}

static double batch_pinocchio(Problem &p, long batch) {
  const size_t n = p.q.size();
  double acc = 0;
  const long long t0 = now_ns();
  for (long i = 0; i < batch; ++i) {
    const size_t s = (size_t)i % n;
    pinocchio::crba(p.model, p.data, p.q[s]);
    pinocchio::rnea(p.model, p.data, p.q[s], p.v[s], p.zero);
    acc += p.data.M(0, 0) + p.data.tau[0];
  }
  const long long t1 = now_ns();
  sink = acc;
  return (double)(t1 - t0) / (double)batch;
}

static void print_samples(const char *key, long batch, std::vector<double> &ns) {
  std::sort(ns.begin(), ns.end());
  std::printf("\"%s\": {\"batch\": %ld, \"ns\": [", key, batch);
  for (size_t s = 0; s < ns.size(); ++s) std::printf("%s%.3f", s ? ", " : "", ns[s]);
  std::printf("]}");
}

static void print_values(const Eigen::MatrixXd &m, const Eigen::VectorXd &b) {
  std::printf("{\"M\": [");
  for (int i = 0; i < NV; ++i)
    for (int j = 0; j < NV; ++j) std::printf("%s%.17g", i || j ? ", " : "", m(i, j));
  std::printf("], \"b\": [");
  for (int i = 0; i < NV; ++i) std::printf("%s%.17g", i ? ", " : "", b[i]);
  std::printf("]}");
}

int main(int argc, char **argv) {
  const bool timing = argc == 6 && std::strcmp(argv[3], "time") == 0;
  if (!timing && !(argc == 4 && std::strcmp(argv[3], "check") == 0)) {
    std::fprintf(stderr, "usage: %s URDF STATES check | %s URDF STATES time SAMPLES TARGET_NS\n", argv[0], argv[0]);
    return 2;
  }
  long samples = 0, target_ns = 0;
  if (timing && ((samples = std::atol(argv[4])) < 1 || (target_ns = std::atol(argv[5])) < 0)) {
    std::fprintf(stderr, "SAMPLES must be >= 1 and TARGET_NS >= 0\n");
    return 2;
  }
  Problem p;
  try {
    load(p, argv[1], argv[2]);
  } catch (const std::exception &e) {
    fail(std::string("Pinocchio could not load ") + argv[1] + ": " + e.what());
  }
  const size_t n = p.q.size();
  int status = 0;
  double worst_m = 0, worst_b = 0;
  std::vector<Eigen::MatrixXd> m_pin(n);
  std::vector<Eigen::VectorXd> b_pin(n);
  for (size_t s = 0; s < n; ++s) {
    Eigen::MatrixXd m_gen;
    Eigen::VectorXd b_gen;
    status |= evaluate(p, s, m_pin[s], b_pin[s], m_gen, b_gen);
    worst_m = std::max(worst_m, rel_diff(m_gen, m_pin[s]));
    worst_b = std::max(worst_b, rel_diff(b_gen, b_pin[s]));
  }
  std::printf("{\"states\": %zu, \"nv\": %d, \"pinocchio_version\": \"%s\", \"eigen_version\": \"%d.%d.%d\", ", n, NV,
              PINOCCHIO_VERSION, EIGEN_WORLD_VERSION, EIGEN_MAJOR_VERSION, EIGEN_MINOR_VERSION);
  std::printf("\"max_rel_diff_M\": %.3e, \"max_rel_diff_b\": %.3e, ", worst_m, worst_b);
  if (!timing) {
    std::printf("\"status\": %d, \"pinocchio\": [", status);
    for (size_t s = 0; s < n; ++s) {
      if (s) std::printf(", ");
      print_values(m_pin[s], b_pin[s]);
    }
    std::printf("]}\n");
    return 0;
  }
  batch_generated(p, 4 * (long)n, &status); /* warm up */
  batch_pinocchio(p, 4 * (long)n);
  long batch_g = 1, batch_p = 1;
  while (batch_g < (1L << 24) && batch_generated(p, batch_g, &status) * (double)batch_g < (double)target_ns)
    batch_g *= 2;
  while (batch_p < (1L << 24) && batch_pinocchio(p, batch_p) * (double)batch_p < (double)target_ns) batch_p *= 2;
  std::vector<double> ns_g((size_t)samples), ns_p((size_t)samples);
  for (long s = 0; s < samples; ++s) {
    ns_g[(size_t)s] = batch_generated(p, batch_g, &status);
    ns_p[(size_t)s] = batch_pinocchio(p, batch_p);
  }
  std::printf("\"status\": %d, ", status);
  print_samples("generated", batch_g, ns_g);
  std::printf(", ");
  print_samples("pinocchio", batch_p, ns_p);
  std::printf("}\n");
  return 0;
}
