/* Generated dynamics vs Pinocchio, timed in one native program. Built and run by bench/pinocchio.py.
 *
 * usage: pinocchio_harness MODEL STATES check
 *        pinocchio_harness MODEL STATES time SAMPLES TARGET_NS
 *
 * MODEL is Pinocchio's own model of the URDF (urdf::buildModel, with a free-flyer root on a floating
 * base, every joint free, saved with saveToText by the pinocchio Python package): loading it here instantiates every algorithm in this
 * translation unit with this file's flags, with no precompiled Pinocchio library linked in (whose
 * Eigen layout need not match -march=native's).
 *
 * STATES (text): "NJ N NB NM" on the first line (NB: 6 on a floating base, 0 on a fixed one; NM mimic
 * joints), then the NJ joint names in our order (q's joint part; a mimic joint has none), then NM lines
 * "MIMICKING MIMICKED MULTIPLIER OFFSET" (made mimic joints here with transformJointIntoMimic, as
 * buildModelFromUrdf(..., mimic=True) does: Pinocchio 4.1 cannot load a saved model that has them),
 * then N states, each q (7 + NJ
 * numbers on a floating base: base position, quaternion x y z w, joint positions; NJ on a fixed one),
 * v, a and tau (NB + NJ numbers each, base entries first, in the base frame). Pinocchio's joints are
 * mapped to ours by name (a continuous joint's angle becomes its (cos, sin)). Every state is converted
 * once, before any timing, for both sides. Pinocchio 4.1's aba and computeRNEADerivatives refuse a
 * model with mimic joints: there those two quantities are left out (listed as "refused").
 *
 * The generated functions are reached through rg_bench_fns (a C table the bench writes per model,
 * compiled with the generated code's flags): each entry takes its input struct and output struct as
 * arrays of doubles. A quantity is one or two generated calls against each of Pinocchio's variants
 * for it; the quantities whose generated functions the model lacks are left out.
 *
 * Statistic: calls run in batches cycling through the states, a batch's size doubles until it lasts
 * TARGET_NS, then SAMPLES batches are timed (CLOCK_MONOTONIC) per side, each sample the mean ns per
 * call of its batch; the sides' samples alternate, so drifts hit all alike. Both modes first compare
 * every state's outputs (Pinocchio's triangular M completed), as the worst over the states of
 * max|ours - pinocchio| / max|pinocchio| per quantity. "check" also prints Pinocchio's outputs in our
 * order. The output is one JSON object.
 *
 * Pinocchio's generated code (CppADCodeGen, bench/pinocchio_codegen.py) is the third side, through
 * rg_pcg_fns (empty when it could not be built): each entry is one quantity's variant, taking its
 * inputs in Pinocchio's order (q, then v, then a or tau) and giving its outputs in Pinocchio's order
 * (mass_matrix: M's upper triangle row by row; the RNEA derivatives: dtau_dq then dtau_dv row-major).
 * Every variant is checked against ours on every state and timed in the same alternation. */
#include <time.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/model.hpp>
#include <pinocchio/algorithm/rnea-derivatives.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>

extern "C" {
typedef struct {
  const char *name;
  int (*call)(const double *in, double *out);
} rg_bench_fn;
extern const rg_bench_fn rg_bench_fns[];
extern const int rg_bench_n;
typedef struct {
  const char *quantity, *name, *label;
  int (*call)(const double *x, double *y);
} rg_pcg_fn;
extern const rg_pcg_fn rg_pcg_fns[];
extern const int rg_pcg_n;
}

using Eigen::MatrixXd;
using Eigen::VectorXd;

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

/* One state in both orders. */
struct State {
  VectorXd q, v, a, tau;             /* ours */
  VectorXd pq, pv, pa, ptau;         /* Pinocchio's */
};

struct Problem {
  pinocchio::Model model;
  pinocchio::Data data;
  int nq = 0, nv = 0, nb = 0;
  bool mimic = false; /* Pinocchio's model has mimic joints */
  std::vector<State> states;
  std::vector<int> perm; /* our v index -> Pinocchio's v index */
};

static void load(Problem &p, const char *model_file, const char *states_file) {
  p.model.loadFromText(model_file);
  std::ifstream in(states_file);
  int nj = 0, n = 0, nm = 0;
  if (!(in >> nj >> n >> p.nb >> nm) || nj < 0 || n < 1 || (p.nb != 0 && p.nb != 6) || nm < 0)
    fail(std::string("cannot read the header of ") + states_file);
  std::vector<std::string> names((size_t)nj);
  for (std::string &name : names)
    if (!(in >> name)) fail("cannot read joint names");
  for (int k = 0; k < nm; ++k) {
    std::string mimicking, mimicked;
    double multiplier = 0, offset = 0;
    if (!(in >> mimicking >> mimicked >> multiplier >> offset)) fail("cannot read mimic rule " + std::to_string(k));
    if (!p.model.existJointName(mimicking) || !p.model.existJointName(mimicked))
      fail("Pinocchio's model has no joint '" + mimicking + "' or '" + mimicked + "'");
    pinocchio::Model out;
    pinocchio::transformJointIntoMimic(p.model, p.model.getJointId(mimicked), p.model.getJointId(mimicking), multiplier,
                                       offset, out);
    p.model = out;
    p.mimic = true;
  }
  p.data = pinocchio::Data(p.model);
  const int nqb = p.nb ? 7 : 0;
  p.nq = nqb + nj;
  p.nv = p.nb + nj;
  if (p.model.nv != p.nv)
    fail("Pinocchio's model has nv = " + std::to_string(p.model.nv) + ", the states " + std::to_string(p.nv));
  if (p.nb && (p.model.joints[1].idx_q() != 0 || p.model.joints[1].nq() != 7))
    fail("Pinocchio's first joint is not the free flyer");
  std::vector<int> q_at(nj), q_len(nj);
  p.perm.resize(p.nv);
  for (int k = 0; k < p.nb; ++k) p.perm[k] = k;
  for (int k = 0; k < nj; ++k) {
    const std::string &name = names[(size_t)k];
    if (!p.model.existJointName(name)) fail("Pinocchio's model has no joint '" + name + "'");
    const auto &joint = p.model.joints[p.model.getJointId(name)];
    if (joint.nv() != 1 || (joint.nq() != 1 && joint.nq() != 2))
      fail("joint '" + name + "' is not a one-degree-of-freedom joint in Pinocchio");
    p.perm[p.nb + k] = joint.idx_v();
    q_at[k] = joint.idx_q();
    q_len[k] = joint.nq();
  }
  for (int s = 0; s < n; ++s) {
    State st;
    st.q.resize(p.nq);
    for (VectorXd *x : {&st.v, &st.a, &st.tau}) x->resize(p.nv);
    for (VectorXd *x : {&st.q, &st.v, &st.a, &st.tau})
      for (int i = 0; i < x->size(); ++i)
        if (!(in >> (*x)[i])) fail("state " + std::to_string(s) + " is incomplete");
    st.pq.resize(p.model.nq);
    st.pq.head(nqb) = st.q.head(nqb);
    for (int k = 0; k < nj; ++k) {
      const double angle = st.q[nqb + k];
      if (q_len[k] == 2) {
        st.pq[q_at[k]] = std::cos(angle);
        st.pq[q_at[k] + 1] = std::sin(angle);
      } else {
        st.pq[q_at[k]] = angle;
      }
    }
    for (VectorXd *x : {&st.pv, &st.pa, &st.ptau}) x->resize(p.nv);
    for (int i = 0; i < p.nv; ++i) {
      st.pv[p.perm[i]] = st.v[i];
      st.pa[p.perm[i]] = st.a[i];
      st.ptau[p.perm[i]] = st.tau[i];
    }
    p.states.push_back(st);
  }
}

/* --- the generated side ----------------------------------------------------------------------- */

/* A generated function: its inputs packed per state as its input struct, and its output struct. */
struct Generated {
  std::string name;
  int (*call)(const double *, double *) = nullptr;
  std::vector<std::vector<double>> in; /* per state */
  std::vector<double> out;
};

static const rg_bench_fn *find_fn(const char *name) {
  for (int i = 0; i < rg_bench_n; ++i)
    if (std::strcmp(rg_bench_fns[i].name, name) == 0) return &rg_bench_fns[i];
  return nullptr;
}

static bool make_generated(const Problem &p, const std::string &name, Generated &g) {
  const rg_bench_fn *fn = find_fn(name.c_str());
  if (!fn) return false;
  g.name = name;
  g.call = fn->call;
  size_t out = 0;
  std::vector<const VectorXd State::*> ins;
  if (name == "mass_matrix") {
    ins = {&State::q};
    out = (size_t)(p.nv * p.nv);
  } else if (name == "bias_forces") {
    ins = {&State::q, &State::v};
    out = (size_t)p.nv;
  } else if (name == "inverse_dynamics") {
    ins = {&State::q, &State::v, &State::a};
    out = (size_t)p.nv;
  } else if (name == "forward_dynamics") {
    ins = {&State::q, &State::v, &State::tau};
    out = (size_t)p.nv;
  } else if (name == "rnea_derivatives") {
    ins = {&State::q, &State::v, &State::a};
    out = (size_t)(2 * p.nv * p.nv);
  } else {
    return false;
  }
  for (const State &st : p.states) {
    std::vector<double> packed;
    for (auto member : ins) packed.insert(packed.end(), (st.*member).data(), (st.*member).data() + (st.*member).size());
    g.in.push_back(packed);
  }
  g.out.assign(out, 0.0);
  return true;
}

/* --- quantities ------------------------------------------------------------------------------- */

struct Variant {
  std::string name;
  std::function<void(Problem &, const State &)> run;
};

/* One call of Pinocchio's generated code: its inputs packed per state, its output buffer. */
struct CgCall {
  std::string quantity;
  int (*call)(const double *, double *) = nullptr;
  std::vector<std::vector<double>> in; /* per state */
  std::vector<double> out;
};

/* A quantity's variant of Pinocchio's generated code (M + bias: one mass and one bias variant). */
struct CgVariant {
  std::string name;
  std::vector<CgCall> calls;
};

struct Quantity {
  std::string name;
  std::vector<Generated> gen;
  std::vector<Variant> pin;
  std::vector<CgVariant> cg;
  /* Pinocchio's outputs after a variant ran, in our order, as one flat vector (row-major matrices). */
  std::function<VectorXd(const Problem &)> pin_out;
};

static MatrixXd full(const MatrixXd &upper) {
  MatrixXd m = upper;
  m.triangularView<Eigen::StrictlyLower>() = m.transpose().triangularView<Eigen::StrictlyLower>();
  return m;
}

static void append_matrix(const Problem &p, const MatrixXd &m, std::vector<double> &out) {
  for (int i = 0; i < p.nv; ++i)
    for (int j = 0; j < p.nv; ++j) out.push_back(m(p.perm[i], p.perm[j]));
}

static void append_vector(const Problem &p, const VectorXd &x, std::vector<double> &out) {
  for (int i = 0; i < p.nv; ++i) out.push_back(x[p.perm[i]]);
}

static VectorXd flat(const std::vector<double> &x) { return Eigen::Map<const VectorXd>(x.data(), (Eigen::Index)x.size()); }

/* The quantities Pinocchio's model refuses (its aba and RNEA derivatives have no mimic joints). */
static std::vector<std::string> refused(const Problem &p) {
  if (!p.mimic) return {};
  return {"forward_dynamics", "rnea_derivatives"};
}

/* The variants of Pinocchio's generated code for one quantity (one function each). */
static std::vector<CgVariant> codegen_for(const Problem &p, const std::string &quantity) {
  std::vector<const VectorXd State::*> ins;
  if (quantity == "mass_matrix")
    ins = {&State::pq};
  else if (quantity == "bias_forces")
    ins = {&State::pq, &State::pv};
  else if (quantity == "inverse_dynamics" || quantity == "rnea_derivatives")
    ins = {&State::pq, &State::pv, &State::pa};
  else if (quantity == "forward_dynamics")
    ins = {&State::pq, &State::pv, &State::ptau};
  std::vector<CgVariant> out;
  for (int k = 0; k < rg_pcg_n; ++k) {
    if (quantity != rg_pcg_fns[k].quantity) continue;
    CgCall c;
    c.quantity = quantity;
    c.call = rg_pcg_fns[k].call;
    for (const State &st : p.states) {
      std::vector<double> packed;
      for (auto m : ins) packed.insert(packed.end(), (st.*m).data(), (st.*m).data() + (st.*m).size());
      c.in.push_back(packed);
    }
    c.out.assign((size_t)(3 * p.nv * p.nv + p.nv), 0.0); /* the largest output: three nv x nv */
    out.push_back({rg_pcg_fns[k].label, {c}});
  }
  return out;
}

/* The variants for a quantity that may be two ("a+b"): every pair of the parts' variants. */
static std::vector<CgVariant> codegen_variants(const Problem &p, const std::string &name) {
  const size_t plus = name.find('+');
  if (plus == std::string::npos) return codegen_for(p, name);
  std::vector<CgVariant> out;
  for (const CgVariant &a : codegen_for(p, name.substr(0, plus)))
    for (const CgVariant &b : codegen_for(p, name.substr(plus + 1))) {
      CgVariant both{a.name + "+" + b.name, a.calls};
      both.calls.insert(both.calls.end(), b.calls.begin(), b.calls.end());
      out.push_back(both);
    }
  return out;
}

/* A generated call's output in our order (row-major matrices), as the generated side gives it. */
static void append_codegen(const Problem &p, const CgCall &c, std::vector<double> &o) {
  const int nv = p.nv;
  if (c.quantity == "mass_matrix") {
    MatrixXd m = MatrixXd::Zero(nv, nv);
    size_t k = 0;
    for (int i = 0; i < nv; ++i)
      for (int j = i; j < nv; ++j) m(i, j) = c.out[k++];
    append_matrix(p, full(m), o);
  } else if (c.quantity == "rnea_derivatives") {
    typedef Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> Row;
    for (int k = 0; k < 2; ++k) append_matrix(p, Eigen::Map<const Row>(c.out.data() + k * nv * nv, nv, nv), o);
  } else {
    append_vector(p, Eigen::Map<const VectorXd>(c.out.data(), nv), o);
  }
}

static VectorXd codegen_out(const Problem &p, CgVariant &v, size_t s) {
  std::vector<double> o;
  for (CgCall &c : v.calls) {
    c.call(c.in[s].data(), c.out.data());
    append_codegen(p, c, o);
  }
  return flat(o);
}

static std::vector<Quantity> quantities(Problem &p) {
  using pinocchio::Convention;
  std::vector<Quantity> out;
  auto crba_local = [](Problem &pr, const State &s) { pinocchio::crba(pr.model, pr.data, s.pq, Convention::LOCAL); };
  auto crba_world = [](Problem &pr, const State &s) { pinocchio::crba(pr.model, pr.data, s.pq, Convention::WORLD); };
  auto nle = [](Problem &pr, const State &s) { pinocchio::nonLinearEffects(pr.model, pr.data, s.pq, s.pv); };
  auto mass_out = [](const Problem &pr) {
    std::vector<double> o;
    append_matrix(pr, full(pr.data.M), o);
    return flat(o);
  };
  auto nle_out = [](const Problem &pr) {
    std::vector<double> o;
    append_vector(pr, pr.data.nle, o);
    return flat(o);
  };
  auto add = [&](const std::string &name, std::vector<std::string> fns, std::vector<Variant> variants,
                 std::function<VectorXd(const Problem &)> pin_out) {
    Quantity q;
    q.name = name;
    const std::vector<std::string> no = refused(p);
    if (std::find(no.begin(), no.end(), name) != no.end()) return;
    for (const std::string &f : fns) {
      Generated g;
      if (!make_generated(p, f, g)) return;
      q.gen.push_back(g);
    }
    q.pin = variants;
    q.pin_out = pin_out;
    q.cg = codegen_variants(p, name);
    out.push_back(q);
  };
  add("mass_matrix+bias_forces", {"mass_matrix", "bias_forces"},
      {{"crba(LOCAL)+nonLinearEffects", [=](Problem &pr, const State &s) { crba_local(pr, s); nle(pr, s); }},
       {"crba(WORLD)+nonLinearEffects", [=](Problem &pr, const State &s) { crba_world(pr, s); nle(pr, s); }}},
      [=](const Problem &pr) {
        VectorXd m = mass_out(pr), b = nle_out(pr), both(m.size() + b.size());
        both << m, b;
        return both;
      });
  add("mass_matrix", {"mass_matrix"}, {{"crba(LOCAL)", crba_local}, {"crba(WORLD)", crba_world}}, mass_out);
  add("bias_forces", {"bias_forces"}, {{"nonLinearEffects", nle}}, nle_out);
  add("inverse_dynamics", {"inverse_dynamics"},
      {{"rnea", [](Problem &pr, const State &s) { pinocchio::rnea(pr.model, pr.data, s.pq, s.pv, s.pa); }}},
      [](const Problem &pr) {
        std::vector<double> o;
        append_vector(pr, pr.data.tau, o);
        return flat(o);
      });
  add("forward_dynamics", {"forward_dynamics"},
      {{"aba(LOCAL)",
        [](Problem &pr, const State &s) { pinocchio::aba(pr.model, pr.data, s.pq, s.pv, s.ptau, Convention::LOCAL); }},
       {"aba(WORLD)",
        [](Problem &pr, const State &s) { pinocchio::aba(pr.model, pr.data, s.pq, s.pv, s.ptau, Convention::WORLD); }}},
      [](const Problem &pr) {
        std::vector<double> o;
        append_vector(pr, pr.data.ddq, o);
        return flat(o);
      });
  add("rnea_derivatives", {"rnea_derivatives"},
      {{"computeRNEADerivatives",
        [](Problem &pr, const State &s) { pinocchio::computeRNEADerivatives(pr.model, pr.data, s.pq, s.pv, s.pa); }}},
      [](const Problem &pr) {
        std::vector<double> o;
        append_matrix(pr, pr.data.dtau_dq, o);
        append_matrix(pr, pr.data.dtau_dv, o);
        return flat(o);
      });
  return out;
}

static VectorXd gen_out(Quantity &q, size_t s, int *status) {
  std::vector<double> o;
  for (Generated &g : q.gen) {
    *status |= g.call(g.in[s].data(), g.out.data());
    o.insert(o.end(), g.out.begin(), g.out.end());
  }
  return flat(o);
}

static double rel_diff(const VectorXd &ours, const VectorXd &ref) {
  const double scale = ref.cwiseAbs().maxCoeff();
  const double err = (ours - ref).cwiseAbs().maxCoeff();
  return scale > 0 ? err / scale : err;
}

static double batch_generated(Problem &p, Quantity &q, long batch, int *status) {
  const size_t n = p.states.size();
  double acc = 0;
  const long long t0 = now_ns();
  for (long i = 0; i < batch; ++i) {
    const size_t s = (size_t)i % n;
    for (Generated &g : q.gen) {
      *status |= g.call(g.in[s].data(), g.out.data());
      acc += g.out[0];
    }
  }
  const long long t1 = now_ns();
  sink = acc;
  return (double)(t1 - t0) / (double)batch;
}

static double batch_pinocchio(Problem &p, const Variant &v, long batch) {
  const size_t n = p.states.size();
  double acc = 0;
  const long long t0 = now_ns();
  for (long i = 0; i < batch; ++i) {
    v.run(p, p.states[(size_t)i % n]);
    acc += p.data.M(0, 0) + p.data.tau[0];
  }
  const long long t1 = now_ns();
  sink = acc;
  return (double)(t1 - t0) / (double)batch;
}

static double batch_codegen(Problem &p, CgVariant &v, long batch) {
  const size_t n = p.states.size();
  double acc = 0;
  const long long t0 = now_ns();
  for (long i = 0; i < batch; ++i) {
    const size_t s = (size_t)i % n;
    for (CgCall &c : v.calls) {
      c.call(c.in[s].data(), c.out.data());
      acc += c.out[0];
    }
  }
  const long long t1 = now_ns();
  sink = acc;
  return (double)(t1 - t0) / (double)batch;
}

static long calibrate(const std::function<double(long)> &batch_ns, long target_ns) {
  batch_ns(8);
  long batch = 1;
  while (batch < (1L << 24) && batch_ns(batch) * (double)batch < (double)target_ns) batch *= 2;
  return batch;
}

static void print_samples(long batch, std::vector<double> &ns) {
  std::sort(ns.begin(), ns.end());
  std::printf("{\"batch\": %ld, \"ns\": [", batch);
  for (size_t s = 0; s < ns.size(); ++s) std::printf("%s%.3f", s ? ", " : "", ns[s]);
  std::printf("]}");
}

static void print_vector(const VectorXd &x) {
  std::printf("[");
  for (Eigen::Index i = 0; i < x.size(); ++i) std::printf("%s%.17g", i ? ", " : "", x[i]);
  std::printf("]");
}

int main(int argc, char **argv) {
  const bool timing = argc == 6 && std::strcmp(argv[3], "time") == 0;
  if (!timing && !(argc == 4 && std::strcmp(argv[3], "check") == 0)) {
    std::fprintf(stderr, "usage: %s MODEL STATES check | %s MODEL STATES time SAMPLES TARGET_NS\n", argv[0], argv[0]);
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
    fail(std::string("could not load ") + argv[1] + ": " + e.what());
  }
  std::vector<Quantity> qs = quantities(p);
  int status = 0;
  std::printf("{\"states\": %zu, \"nv\": %d, \"pinocchio_version\": \"%s\", \"eigen_version\": \"%d.%d.%d\", ",
              p.states.size(), p.nv, PINOCCHIO_VERSION, EIGEN_WORLD_VERSION, EIGEN_MAJOR_VERSION, EIGEN_MINOR_VERSION);
  std::printf("\"refused\": [");
  const std::vector<std::string> no = refused(p);
  for (size_t k = 0; k < no.size(); ++k) std::printf("%s\"%s\"", k ? ", " : "", no[k].c_str());
  std::printf("], \"quantities\": {");
  for (size_t k = 0; k < qs.size(); ++k) {
    Quantity &q = qs[k];
    double worst = 0, worst_cg = 0;
    std::vector<VectorXd> ref;
    for (size_t s = 0; s < p.states.size(); ++s) {
      const VectorXd ours = gen_out(q, s, &status);
      for (CgVariant &v : q.cg) worst_cg = std::max(worst_cg, rel_diff(codegen_out(p, v, s), ours));
      for (const Variant &v : q.pin) {
        v.run(p, p.states[s]);
        const VectorXd theirs = q.pin_out(p);
        worst = std::max(worst, rel_diff(ours, theirs));
        if (&v == &q.pin.front()) ref.push_back(theirs);
      }
    }
    std::printf("%s\"%s\": {\"max_rel_diff\": %.3e, \"max_rel_diff_codegen\": %.3e, \"generated_calls\": [",
                k ? ", " : "", q.name.c_str(), worst, worst_cg);
    for (size_t g = 0; g < q.gen.size(); ++g) std::printf("%s\"%s\"", g ? ", " : "", q.gen[g].name.c_str());
    std::printf("]");
    if (!timing) {
      std::printf(", \"pinocchio\": [");
      for (size_t s = 0; s < ref.size(); ++s) {
        if (s) std::printf(", ");
        print_vector(ref[s]);
      }
      std::printf("]}");
      continue;
    }
    const long batch_g = calibrate([&](long b) { return batch_generated(p, q, b, &status); }, target_ns);
    std::vector<long> batch_p;
    for (const Variant &v : q.pin) batch_p.push_back(calibrate([&](long b) { return batch_pinocchio(p, v, b); }, target_ns));
    std::vector<long> batch_c;
    for (CgVariant &v : q.cg) batch_c.push_back(calibrate([&](long b) { return batch_codegen(p, v, b); }, target_ns));
    std::vector<double> ns_g((size_t)samples);
    std::vector<std::vector<double>> ns_p(q.pin.size(), std::vector<double>((size_t)samples));
    std::vector<std::vector<double>> ns_c(q.cg.size(), std::vector<double>((size_t)samples));
    for (long s = 0; s < samples; ++s) {
      ns_g[(size_t)s] = batch_generated(p, q, batch_g, &status);
      for (size_t v = 0; v < q.pin.size(); ++v) ns_p[v][(size_t)s] = batch_pinocchio(p, q.pin[v], batch_p[v]);
      for (size_t v = 0; v < q.cg.size(); ++v) ns_c[v][(size_t)s] = batch_codegen(p, q.cg[v], batch_c[v]);
    }
    std::printf(", \"generated\": ");
    print_samples(batch_g, ns_g);
    std::printf(", \"pinocchio\": {");
    for (size_t v = 0; v < q.pin.size(); ++v) {
      std::printf("%s\"%s\": ", v ? ", " : "", q.pin[v].name.c_str());
      print_samples(batch_p[v], ns_p[v]);
    }
    std::printf("}, \"codegen\": {");
    for (size_t v = 0; v < q.cg.size(); ++v) {
      std::printf("%s\"%s\": ", v ? ", " : "", q.cg[v].name.c_str());
      print_samples(batch_c[v], ns_c[v]);
    }
    std::printf("}}");
  }
  std::printf("}, \"status\": %d}\n", status);
  return 0;
}
