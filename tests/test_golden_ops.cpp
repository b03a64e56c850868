// Golden checks against PyTorch: tests/golden/*.safetensors (written by tests/golden/make_golden.py
// with Debian's python3-torch, computed in float64 from float32 inputs) hold inputs, the upstream
// gradient gy, the output y and grad_<input> for every input. We run our float ops forward and
// backward on the same inputs and compare within float tolerance.
#include <catch2/catch.hpp>

#include "compare.h"
#include <cmath>
#include <functional>
#include <map>
#include <sstream>

#include "tensor/ops.h"
#include "tensor/safetensors.h"

using namespace genudc;

namespace {

struct Golden {
  SafeTensors st;
  std::map<std::string, Tensor> in;  // leaves requiring grad, by name

  explicit Golden(const std::string& name, const std::vector<std::string>& inputs)
      : st(load_safetensors(std::string(GENUDC_SOURCE_DIR) + "/tests/golden/" + name + ".safetensors")) {
    for (const std::string& n : inputs)
      if (st.has(n)) in[n] = tensor(n).set_requires_grad();
  }
  Tensor tensor(const std::string& n) const {
    const StTensor& t = st.get(n, DType::F32);
    return Tensor::from_vector(Shape(t.shape), std::vector<float>(t.f32(), t.f32() + t.numel()));
  }
  Tensor input(const std::string& n) const { return in.count(n) ? in.at(n) : Tensor(); }
  int meta_int(const std::string& k) const { return std::stoi(st.meta(k)); }
  float meta_float(const std::string& k) const { return std::stof(st.meta(k)); }
};

// Worst |got - want| relative to max |want| (compare.h: so small entries of a large tensor do not
// dominate).
double scaled_error(const Tensor& got, const Tensor& want, std::string& where) {
  REQUIRE(got.shape() == want.shape());
  const testing::Worst w = testing::worst_error(got.to_vector(), want.to_vector(), testing::Tolerance{0, 0, 1, 1e-30});
  where = w.str();
  return w.ratio;
}

// Runs `op` on the fixture's inputs, then backward with gy; compares y and every grad_<input>.
void check_golden(const std::string& name, const std::vector<std::string>& inputs,
                  const std::function<Tensor(const Golden&)>& op, double tol = 2e-6) {
  Golden g(name, inputs);
  Tensor y = op(g);
  std::string where;
  const double ey = scaled_error(y, g.tensor("y"), where);
  INFO(name << " forward: scaled err " << ey << " at " << where);
  CHECK(ey < tol);
  y.backward(g.tensor("gy"));
  for (const auto& [n, t] : g.in) {
    const double e = scaled_error(t.grad(), g.tensor("grad_" + n), where);
    INFO(name << " grad_" << n << ": scaled err " << e << " at " << where);
    CHECK(e < tol);
  }
}

Tensor conv_op(const Golden& g) {
  return conv3d(g.input("x"), g.input("weight"), g.input("bias"), g.meta_int("stride"), g.meta_int("padding"));
}

}  // namespace

TEST_CASE("golden: conv3d k1/k3, stride 1/2, padding 0/1, with and without bias", "[golden][conv3d]") {
  for (const char* name : {"conv3d_k1_s1_p0", "conv3d_k1_s2_p0", "conv3d_k3_s1_p1", "conv3d_k3_s1_p0", "conv3d_k3_s2_p1"})
    check_golden(name, {"x", "weight", "bias"}, conv_op);
}

TEST_CASE("golden: group_norm and group_norm_silu", "[golden][norm]") {
  check_golden("group_norm", {"x", "gamma", "beta"}, [](const Golden& g) {
    return group_norm(g.input("x"), g.meta_int("groups"), g.input("gamma"), g.input("beta"), g.meta_float("eps"));
  });
  check_golden("group_norm_silu", {"x", "gamma", "beta"}, [](const Golden& g) {
    return group_norm_silu(g.input("x"), g.meta_int("groups"), g.input("gamma"), g.input("beta"), g.meta_float("eps"));
  });
}

TEST_CASE("golden: attention3d single and multi-head", "[golden][attention]") {
  for (const char* name : {"attention_1head", "attention_3heads"})
    check_golden(name, {"q", "k", "v"}, [](const Golden& g) {
      return attention3d(g.input("q"), g.input("k"), g.input("v"), g.meta_int("heads"));
    });
}

TEST_CASE("golden: upsample_nearest2x and avg_pool2x", "[golden][resample]") {
  check_golden("upsample_nearest2x", {"x"}, [](const Golden& g) { return upsample_nearest2x(g.input("x")); });
  check_golden("avg_pool2x", {"x"}, [](const Golden& g) { return avg_pool2x(g.input("x")); });
}

TEST_CASE("golden: chain x + conv3d(silu(group_norm(x)))", "[golden][chain]") {
  check_golden("chain_gn_silu_conv_residual", {"x", "gamma", "beta", "weight", "bias"}, [](const Golden& g) {
    const Tensor x = g.input("x");
    const Tensor h = silu(group_norm(x, g.meta_int("groups"), g.input("gamma"), g.input("beta"), g.meta_float("eps")));
    return add(x, conv3d(h, g.input("weight"), g.input("bias"), g.meta_int("stride"), g.meta_int("padding")));
  });
  // the fused group_norm_silu on the same chain
  check_golden("chain_gn_silu_conv_residual", {"x", "gamma", "beta", "weight", "bias"}, [](const Golden& g) {
    const Tensor x = g.input("x");
    const Tensor h = group_norm_silu(x, g.meta_int("groups"), g.input("gamma"), g.input("beta"), g.meta_float("eps"));
    return add(x, conv3d(h, g.input("weight"), g.input("bias"), g.meta_int("stride"), g.meta_int("padding")));
  });
}

TEST_CASE("golden: a missing fixture is a clear error naming the file", "[golden]") {
  REQUIRE_THROWS_WITH(Golden("no_such_fixture", {"x"}), Catch::Contains("no_such_fixture.safetensors"));
}
