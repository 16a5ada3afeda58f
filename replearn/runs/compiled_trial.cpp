// One trial of a rigid robot under a PD-plus-table command, in one call (replearn.runs.compiled).
//
// The dynamics are Pinocchio's own: the model comes from the Python pin.Model's text archive
// (Model::loadFromString) and aba / crba / nonLinearEffects are the explicit instantiations
// in libpinocchio_default, the code pin.aba runs from Python. The arithmetic outside them is
// run_trial's, operation for operation (built with -ffp-contract=off: no fused multiply-add).
// A plain C ABI: Python calls it through ctypes (no binding library needed). A call works in
// its own Data, so calls from several threads may run at once (ctypes releases the GIL).
// The lockstep batch's entries (rl_batch_*) step B runs' states, each on its own robot, in one
// call: pin.aba per run without Python between the calls (replearn.runs.lockstep).

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <exception>
#include <memory>
#include <string>
#include <vector>

namespace {

using Vec = Eigen::VectorXd;
using Ref = Eigen::Ref<const Vec>;

struct Robot {
  pinocchio::Model model;
  // Robot.configuration: a continuous joint's angle as (cos, sin), the others copied.
  std::vector<std::pair<int, int>> continuous;  // (idx_q, idx_v)
  std::vector<std::pair<int, int>> plain;       // (idx_q, idx_v) per coordinate
};

// What one call works in (its own, so that calls from several threads do not share it).
struct Work {
  const Robot& robot;
  pinocchio::Data data;
  Vec cfg;

  explicit Work(const Robot& r) : robot(r), data(r.model), cfg(Vec::Zero(r.model.nq)) {}

  void configure(const double* q) {
    for (const auto& p : robot.plain) cfg[p.first] = q[p.second];
    for (const auto& c : robot.continuous) {
      cfg[c.first] = std::cos(q[c.second]);
      cfg[c.first + 1] = std::sin(q[c.second]);
    }
  }
};

// e . e summed in order from 0: form 0 a product then a sum per term, form 1 a fused
// multiply-add per term (OpenBLAS's ddot below 16 terms on a machine with FMA).
double dot(int form, int n, const double* e) {
  double s = 0.0;
  if (form == 1) {
    for (int j = 0; j < n; ++j) s = std::fma(e[j], e[j], s);
  } else {
    for (int j = 0; j < n; ++j) s += e[j] * e[j];
  }
  return s;
}

void say(char* err, int size, const std::string& what) {
  if (err && size > 0) {
    std::strncpy(err, what.c_str(), size - 1);
    err[size - 1] = '\0';
  }
}

}  // namespace

extern "C" {

// A robot from the text archive of a pin.Model; null (and the reason in err) on failure.
void* rl_robot_new(const char* archive, char* err, int size) {
  try {
    auto* r = new Robot();
    r->model.loadFromString(std::string(archive));
    for (std::size_t j = 1; j < r->model.joints.size(); ++j) {
      const auto& joint = r->model.joints[j];
      if (joint.nq() == 2 && joint.nv() == 1) {
        r->continuous.emplace_back(joint.idx_q(), joint.idx_v());
      } else if (joint.nq() == joint.nv()) {
        for (int k = 0; k < joint.nq(); ++k) r->plain.emplace_back(joint.idx_q() + k, joint.idx_v() + k);
      } else {
        delete r;
        say(err, size, "a joint with nq != nv that is not a continuous joint");
        return nullptr;
      }
    }
    return r;
  } catch (const std::exception& e) {
    say(err, size, e.what());
    return nullptr;
  }
}

void rl_robot_free(void* robot) { delete static_cast<Robot*>(robot); }

int rl_version() { return 2; }

// e . e of each row of E (count, n) into out (count) in the summation ``form`` (dot above).
void rl_dots(int form, int n, long count, const double* E, double* out) {
  for (long k = 0; k < count; ++k) out[k] = dot(form, n, E + k * n);
}

// One trial. Arrays are C-ordered doubles: ref_q, ref_v (N + 1, n); table (N, n); outputs
// Q, V (N + 1, n) and U, FB, FF (N, n); x (2n) holds the start and, on return, the last state.
// feedback 0: fb = 0 (no PD). model: null for the PD form, else computed torque on that robot (fb = M(q) pd,
// ff = M(q) table_i + h(q, v)). effort, ff_limit: null or (n). integrator: 0 RK4, 1 Euler.
// lam: null for the PD, else the feedback on r of the two-mode laws (RFeedback, with the
// PD form): e = q - ref_q, r = (v - ref_v) + lam e, fb = -rgain r - beta r (e . e) in the
// summation dot_form, and learnt (N, n) = table - learn r.
// Returns -1 when the trial ran to the end, else the sample i whose step diverged.
long rl_trial(void* plant_p, void* model_p, int n, long N, double dt, int integrator,
              double* x, const double* ref_q, const double* ref_v, const double* kp,
              const double* kd, int feedback, const double* table, const double* effort,
              const double* ff_limit, double limit, double* Q, double* V, double* U,
              double* FB, double* FF, const double* lam, const double* rgain,
              const double* beta, const double* learn, double* learnt, int dot_form) {
  Work plant(*static_cast<const Robot*>(plant_p));
  std::unique_ptr<Work> model;
  if (model_p != nullptr) model = std::make_unique<Work>(*static_cast<const Robot*>(model_p));
  const int m = 2 * n;
  std::vector<double> xs(x, x + m), k1(m), k2(m), k3(m), k4(m), tmp(m), u(n), pd(n), e(n), r(n);
  Vec vq(n), vv(n), vu(n);
  const double limit2 = limit * limit;

  // x' = (v, aba(cfg(q), v, u)): RigidPlant.derivative.
  auto derivative = [&](const double* s, double* out) {
    plant.configure(s);
    for (int j = 0; j < n; ++j) {
      vv[j] = s[n + j];
      vu[j] = u[j];
      out[j] = s[n + j];
    }
    const Vec& a = pinocchio::aba(plant.robot.model, plant.data, Ref(plant.cfg), Ref(vv), Ref(vu),
                                  pinocchio::Convention::LOCAL);  // RigidPlant.CONVENTION
    for (int j = 0; j < n; ++j) out[n + j] = a[j];
  };

  for (long i = 0; i <= N; ++i) {
    const double* q = xs.data();
    const double* v = xs.data() + n;
    std::memcpy(Q + i * n, q, n * sizeof(double));
    std::memcpy(V + i * n, v, n * sizeof(double));
    if (i == N) break;
    const double* qd = ref_q + i * n;
    const double* vd = ref_v + i * n;
    const double* h = table + i * n;
    double* fb = FB + i * n;
    double* ff = FF + i * n;
    if (lam != nullptr) {  // TwoMode.command: (4.12), (4.25), (4.27)
      for (int j = 0; j < n; ++j) {
        e[j] = q[j] - qd[j];
        r[j] = (v[j] - vd[j]) + lam[j] * e[j];
      }
      const double ee = dot(dot_form, n, e.data());
      double* store = learnt + i * n;
      for (int j = 0; j < n; ++j) {
        pd[j] = (-rgain[j]) * r[j] - (beta[j] * r[j]) * ee;
        store[j] = h[j] - learn[j] * r[j];
      }
    } else {
      for (int j = 0; j < n; ++j) {
        pd[j] = feedback ? -kp[j] * (q[j] - qd[j]) - kd[j] * (v[j] - vd[j]) : 0.0;
      }
    }
    if (model == nullptr) {
      for (int j = 0; j < n; ++j) {
        fb[j] = pd[j];
        ff[j] = h[j];
      }
    } else {  // ComputedTorque.command: M~ symmetrised from crba's upper triangle
      model->configure(q);
      for (int j = 0; j < n; ++j) vv[j] = v[j];
      pinocchio::crba(model->robot.model, model->data, Ref(model->cfg));
      Eigen::MatrixXd M = model->data.M.triangularView<Eigen::Upper>();
      M.triangularView<Eigen::StrictlyLower>() = M.transpose();
      Eigen::Map<const Vec> pdv(pd.data(), n), hv(h, n);
      Vec fbv = M * pdv;
      Vec ffv = M * hv;
      const Vec& nle =
          pinocchio::nonLinearEffects(model->robot.model, model->data, Ref(model->cfg), Ref(vv));
      for (int j = 0; j < n; ++j) {
        fb[j] = fbv[j];
        ff[j] = ffv[j] + nle[j];
      }
    }
    if (ff_limit != nullptr) {  // ModelILC.command: the feedforward keeps the sum in limits
      for (int j = 0; j < n; ++j) ff[j] = std::min(std::max(ff[j], -ff_limit[j] - fb[j]), ff_limit[j] - fb[j]);
    }
    for (int j = 0; j < n; ++j) {
      double uj = fb[j] + ff[j];
      if (effort != nullptr) uj = std::min(std::max(uj, -effort[j]), effort[j]);
      u[j] = uj;
      U[i * n + j] = uj;
    }
    if (integrator == 0) {  // integrators.rk4
      const double half = 0.5 * dt;
      derivative(xs.data(), k1.data());
      for (int j = 0; j < m; ++j) tmp[j] = xs[j] + half * k1[j];
      derivative(tmp.data(), k2.data());
      for (int j = 0; j < m; ++j) tmp[j] = xs[j] + half * k2[j];
      derivative(tmp.data(), k3.data());
      for (int j = 0; j < m; ++j) tmp[j] = xs[j] + dt * k3[j];
      derivative(tmp.data(), k4.data());
      const double sixth = dt / 6.0;
      for (int j = 0; j < m; ++j) xs[j] = xs[j] + sixth * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j]);
    } else {  // integrators.semi_implicit_euler
      derivative(xs.data(), k1.data());
      for (int j = 0; j < n; ++j) xs[n + j] = xs[n + j] + dt * k1[n + j];
      for (int j = 0; j < n; ++j) xs[j] = xs[j] + dt * xs[n + j];
    }
    double s = 0.0, big = 0.0;
    for (int j = 0; j < m; ++j) s += xs[j] * xs[j];
    if (!(s < limit2)) {
      for (int j = 0; j < m; ++j) big = std::max(big, std::abs(xs[j]));
      if (!(big < limit) || std::isnan(s)) {
        std::memcpy(x, xs.data(), m * sizeof(double));
        return i;
      }
    }
  }
  std::memcpy(x, xs.data(), m * sizeof(double));
  return -1;
}

}  // extern "C"

// The lockstep batch (replearn.runs.lockstep): B runs, each on its own robot, stepped in one
// call with lockstep._rk4 / _euler's arithmetic and RigidPlant.derivative's aba, per run.
namespace {

struct Batch {
  std::vector<std::unique_ptr<Work>> works;
  int n;
  std::vector<double> k1, k2, k3, k4, tmp;

  // x' = (v, aba(q, v, u)) of run b; s and out (2n), u (n). Robots with nq == nv only.
  void derivative(int b, const double* s, const double* u, double* out) {
    Work& w = *works[b];
    Eigen::Map<const Vec> q(s, n), v(s + n, n), tau(u, n);
    for (int j = 0; j < n; ++j) out[j] = s[n + j];
    const Vec& a = pinocchio::aba(w.robot.model, w.data, Ref(q), Ref(v), Ref(tau),
                                  pinocchio::Convention::LOCAL);  // RigidPlant.CONVENTION
    for (int j = 0; j < n; ++j) out[n + j] = a[j];
  }
};

}  // namespace

extern "C" {

// A batch of B runs on the robots ``robots`` (rl_robot_new's, B of them, nq == nv == n).
void* rl_batch_new(void** robots, int B, int n) {
  auto* batch = new Batch();
  batch->n = n;
  for (int b = 0; b < B; ++b) batch->works.push_back(std::make_unique<Work>(*static_cast<const Robot*>(robots[b])));
  for (auto* v : {&batch->k1, &batch->k2, &batch->k3, &batch->k4, &batch->tmp}) v->assign(2 * n, 0.0);
  return batch;
}

void rl_batch_free(void* batch) { delete static_cast<Batch*>(batch); }

// One step of every run: x, out (B, 2n), u (B, n), C-ordered; integrator 0 RK4, 1 Euler.
void rl_batch_step(void* batch_p, double dt, int integrator, const double* x, const double* u,
                   double* out) {
  Batch& bt = *static_cast<Batch*>(batch_p);
  const int n = bt.n, m = 2 * n;
  double *k1 = bt.k1.data(), *k2 = bt.k2.data(), *k3 = bt.k3.data(), *k4 = bt.k4.data();
  double* tmp = bt.tmp.data();
  for (std::size_t b = 0; b < bt.works.size(); ++b) {
    const double* xs = x + b * m;
    const double* ub = u + b * n;
    double* o = out + b * m;
    if (integrator == 0) {  // lockstep._rk4
      const double half = 0.5 * dt;
      bt.derivative(b, xs, ub, k1);
      for (int j = 0; j < m; ++j) tmp[j] = xs[j] + half * k1[j];
      bt.derivative(b, tmp, ub, k2);
      for (int j = 0; j < m; ++j) tmp[j] = xs[j] + half * k2[j];
      bt.derivative(b, tmp, ub, k3);
      for (int j = 0; j < m; ++j) tmp[j] = xs[j] + dt * k3[j];
      bt.derivative(b, tmp, ub, k4);
      const double sixth = dt / 6.0;
      for (int j = 0; j < m; ++j) o[j] = xs[j] + sixth * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j]);
    } else {  // lockstep._euler
      bt.derivative(b, xs, ub, k1);
      for (int j = 0; j < n; ++j) o[n + j] = xs[n + j] + dt * k1[n + j];
      for (int j = 0; j < n; ++j) o[j] = xs[j] + dt * o[n + j];
    }
  }
}

}  // extern "C"
