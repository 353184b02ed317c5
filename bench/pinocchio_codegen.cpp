/* Pinocchio's own generated code (CppADCodeGen) for one model: the C sources of each quantity's
 * variants. Built and run by bench/pinocchio_codegen.py.
 *
 * usage: pinocchio_codegen MODEL OUTDIR [VARIANT,VARIANT,...]
 *
 * MODEL is Pinocchio's model saved with saveToText (as for bench/pinocchio_harness.cpp). Every variant
 * is a CodeGenBase: Pinocchio's own classes where it ships one (CodeGenCRBA, CodeGenRNEA, CodeGenABA,
 * CodeGenRNEADerivatives), and the same construction for what it does not (crba and aba in the LOCAL
 * convention, nonLinearEffects, the RNEA derivatives without dtau_da, which is M). Each is taped,
 * optimised by CppAD ("no_compare_op", as Pinocchio's classes do) and written by CppADCodeGen's C
 * source generator into OUTDIR/<variant>/ (emptied first); the function timed is
 * <variant>_forward_zero(in, out, atomic) in <variant>_forward_zero.c, with the parts CppADCodeGen splits
 * a long function into in <variant>_forward_zero__<k>.c. OUTDIR/variants.txt, written last, lists
 * "QUANTITY VARIANT LABEL" per line. With a list of variants, only those are written.
 *
 * Inputs and outputs, in Pinocchio's joint order: mass_matrix takes q and gives M's upper triangle row
 * by row (as CodeGenCRBA); bias_forces q, v -> nle; inverse_dynamics q, v, a -> tau; forward_dynamics
 * q, v, tau -> ddq; rnea_derivatives q, v, a -> dtau_dq, dtau_dv (then dtau_da for the stock class),
 * each row-major. */
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <pinocchio/codegen/cppadcg-algo.hpp>
#include <pinocchio/serialization.hpp>

using Gen = pinocchio::CodeGenBase<double>;
using pinocchio::Convention;

/* A variant Pinocchio does not ship, written as its own classes are: X -> Y through one algorithm. */
struct Custom : Gen {
  using Map = std::function<void(ADModel &, ADData &, const ADVectorXs &, ADVectorXs &)>;
  Map map;
  Custom(const Model &model, Eigen::Index nx, Eigen::Index ny, const std::string &name, Map f)
      : Gen(model, nx, ny, name, "rg"), map(std::move(f)) {
    build_jacobian = false;
  }
  void buildMap() override {
    CppAD::Independent(ad_X);
    map(ad_model, ad_data, ad_X, ad_Y);
    ad_fun.Dependent(ad_X, ad_Y);
    ad_fun.optimize("no_compare_op");
  }
};

static void upper(const Gen::ADModel &m, const Gen::ADData &d, Gen::ADVectorXs &y) {
  Eigen::Index k = 0;
  for (Eigen::Index i = 0; i < m.nv; ++i)
    for (Eigen::Index j = i; j < m.nv; ++j) y[k++] = d.M(i, j);
}

struct Variant {
  std::string quantity, name, label;
  std::function<std::unique_ptr<Gen>(const pinocchio::Model &)> make;
};

static std::vector<Variant> variants() {
  using M = pinocchio::Model;
  using Map = Custom::Map;
  auto custom = [](const std::string &name, int inputs, int outputs, Map f) {
    return [=](const M &m) -> std::unique_ptr<Gen> {
      const Eigen::Index nx = m.nq + (inputs - 1) * m.nv;
      const Eigen::Index ny = outputs < 0 ? m.nv * (m.nv + 1) / 2 : outputs * m.nv * (outputs > 1 ? m.nv : 1);
      return std::unique_ptr<Gen>(new Custom(m, nx, ny, name, f));
    };
  };
  auto q_of = [](const Gen::ADModel &m, const Gen::ADVectorXs &x) { return x.head(m.nq).eval(); };
  auto v_of = [](const Gen::ADModel &m, const Gen::ADVectorXs &x, int k) { return x.segment(m.nq + k * m.nv, m.nv).eval(); };
  return {
      {"mass_matrix", "pcg_crba_local", "crba(LOCAL)",
       custom("pcg_crba_local", 1, -1,
              [=](Gen::ADModel &m, Gen::ADData &d, const Gen::ADVectorXs &x, Gen::ADVectorXs &y) {
                pinocchio::crba(m, d, q_of(m, x), Convention::LOCAL);
                upper(m, d, y);
              })},
      {"mass_matrix", "pcg_crba_world", "CodeGenCRBA (crba WORLD)",
       [](const M &m) { return std::unique_ptr<Gen>(new pinocchio::CodeGenCRBA<double>(m, "pcg_crba_world")); }},
      {"bias_forces", "pcg_nle", "nonLinearEffects",
       custom("pcg_nle", 2, 1,
              [=](Gen::ADModel &m, Gen::ADData &d, const Gen::ADVectorXs &x, Gen::ADVectorXs &y) {
                y = pinocchio::nonLinearEffects(m, d, q_of(m, x), v_of(m, x, 0));
              })},
      {"inverse_dynamics", "pcg_rnea", "CodeGenRNEA",
       [](const M &m) { return std::unique_ptr<Gen>(new pinocchio::CodeGenRNEA<double>(m, "pcg_rnea")); }},
      {"forward_dynamics", "pcg_aba_local", "aba(LOCAL)",
       custom("pcg_aba_local", 3, 1,
              [=](Gen::ADModel &m, Gen::ADData &d, const Gen::ADVectorXs &x, Gen::ADVectorXs &y) {
                y = pinocchio::aba(m, d, q_of(m, x), v_of(m, x, 0), v_of(m, x, 1), Convention::LOCAL);
              })},
      {"forward_dynamics", "pcg_aba_world", "CodeGenABA (aba WORLD)",
       [](const M &m) { return std::unique_ptr<Gen>(new pinocchio::CodeGenABA<double>(m, "pcg_aba_world")); }},
      {"rnea_derivatives", "pcg_rnea_derivatives", "computeRNEADerivatives (dtau_dq, dtau_dv)",
       custom("pcg_rnea_derivatives", 3, 2,
              [=](Gen::ADModel &m, Gen::ADData &d, const Gen::ADVectorXs &x, Gen::ADVectorXs &y) {
                using Row = Eigen::Matrix<Gen::ADScalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
                Gen::ADMatrixXs dq = Gen::ADMatrixXs::Zero(m.nv, m.nv), dv = dq, da = dq;
                pinocchio::computeRNEADerivatives(m, d, q_of(m, x), v_of(m, x, 0), v_of(m, x, 1), dq, dv, da);
                Eigen::Map<Row>(y.data(), m.nv, m.nv) = dq;
                Eigen::Map<Row>(y.data() + m.nv * m.nv, m.nv, m.nv) = dv;
              })},
      {"rnea_derivatives", "pcg_rnea_derivatives_stock", "CodeGenRNEADerivatives",
       [](const M &m) {
         return std::unique_ptr<Gen>(new pinocchio::CodeGenRNEADerivatives<double>(m, "pcg_rnea_derivatives_stock"));
       }},
  };
}

int main(int argc, char **argv) {
  if (argc != 3 && argc != 4) {
    std::fprintf(stderr, "usage: %s MODEL OUTDIR [VARIANT,VARIANT,...]\n", argv[0]);
    return 2;
  }
  const std::string only = argc == 4 ? "," + std::string(argv[3]) + "," : "";
  pinocchio::Model model;
  try {
    model.loadFromText(argv[1]);
  } catch (const std::exception &e) {
    std::fprintf(stderr, "pinocchio_codegen: could not load %s: %s\n", argv[1], e.what());
    return 2;
  }
  const std::string out = argv[2];
  std::string listing;
  for (const Variant &v : variants()) {
    if (!only.empty() && only.find("," + v.name + ",") == std::string::npos) continue;
    std::fprintf(stderr, "pinocchio_codegen: %s\n", v.name.c_str());
    try {
      std::filesystem::remove_all(out + "/" + v.name); /* no part of an earlier model's code is left */
      std::unique_ptr<Gen> gen = v.make(model);
      gen->initLib();
      CppAD::cg::ModelLibraryCSourceGen<double> lib(gen->codeGenerator());
      CppAD::cg::SaveFilesModelLibraryProcessor<double>::saveLibrarySourcesTo(lib, out + "/" + v.name);
    } catch (const std::exception &e) {
      std::fprintf(stderr, "pinocchio_codegen: %s failed: %s\n", v.name.c_str(), e.what());
      return 1;
    }
    listing += v.quantity + ' ' + v.name + ' ' + v.label + '\n';
  }
  std::ofstream list(out + "/variants.txt"); /* last: the list names only what was written */
  list << listing;
  return list.good() ? 0 : 1;
}
