// The plain C++ loop that bench_compiled_trial.py compares the compiled trial with: the same
// trial (RK4 of aba, PD plus a table, clipping at the effort limits, every sample stored),
// written out by hand on Pinocchio's header-only templates (compiled here at -O3), with nothing
// around it. Built by the benchmark; not part of the package.

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>

#include <algorithm>
#include <string>

struct Reference {
  pinocchio::Model model;
  pinocchio::Data data;
};

extern "C" {

void* ref_new(const char* archive) {
  auto* r = new Reference();
  r->model.loadFromString(std::string(archive));
  r->data = pinocchio::Data(r->model);
  return r;
}

void ref_free(void* r) { delete static_cast<Reference*>(r); }

// x (2n) the start; ref_q, ref_v (N + 1, n); table (N, n); Q, V (N + 1, n); U, FB (N, n).
void ref_trial(void* handle, int n, long N, double dt, const double* x, const double* ref_q,
               const double* ref_v, const double* kp, const double* kd, const double* table,
               const double* effort, double* Q, double* V, double* U, double* FB) {
  auto& r = *static_cast<Reference*>(handle);
  using Vec = Eigen::VectorXd;
  Vec q = Eigen::Map<const Vec>(x, n), v = Eigen::Map<const Vec>(x + n, n), u(n);
  const double h = 0.5 * dt;
  for (long i = 0; i < N; ++i) {
    Eigen::Map<Vec>(Q + i * n, n) = q;
    Eigen::Map<Vec>(V + i * n, n) = v;
    for (int j = 0; j < n; ++j) {
      const double fb = -kp[j] * (q[j] - ref_q[i * n + j]) - kd[j] * (v[j] - ref_v[i * n + j]);
      FB[i * n + j] = fb;
      u[j] = std::min(std::max(fb + table[i * n + j], -effort[j]), effort[j]);
      U[i * n + j] = u[j];
    }
    const Vec a1 = pinocchio::aba(r.model, r.data, q, v, u);
    const Vec q2 = q + h * v, v2 = v + h * a1;
    const Vec a2 = pinocchio::aba(r.model, r.data, q2, v2, u);
    const Vec q3 = q + h * v2, v3 = v + h * a2;
    const Vec a3 = pinocchio::aba(r.model, r.data, q3, v3, u);
    const Vec q4 = q + dt * v3, v4 = v + dt * a3;
    const Vec a4 = pinocchio::aba(r.model, r.data, q4, v4, u);
    q += (dt / 6.0) * (v + 2.0 * (v2 + v3) + v4);
    v += (dt / 6.0) * (a1 + 2.0 * (a2 + a3) + a4);
  }
  Eigen::Map<Vec>(Q + N * n, n) = q;
  Eigen::Map<Vec>(V + N * n, n) = v;
}

}  // extern "C"
