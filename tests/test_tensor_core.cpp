// Tensor core: shapes, views, allocator, RNG, autograd tape mechanics, safetensors container.
#include <catch2/catch.hpp>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <omp.h>
#include <tuple>

#include "tensor/autograd.h"
#include "tensor/cpu.h"
#include "tensor/fileio.h"
#include "tensor/rng.h"
#include "tensor/safetensors.h"
#include "tensor/storage.h"
#include "tensor/tensor.h"

using namespace genudc;

TEST_CASE("tensor: creation, strides, alignment", "[tensor]") {
  Tensor t = Tensor::zeros({2, 3, 4});
  REQUIRE(t.numel() == 24);
  REQUIRE(t.strides()[0] == 12);
  REQUIRE(t.strides()[1] == 4);
  REQUIRE(t.strides()[2] == 1);
  REQUIRE(t.is_contiguous());
  REQUIRE(reinterpret_cast<uintptr_t>(t.data()) % 64 == 0);
  REQUIRE(t.size(-1) == 4);
  REQUIRE_THROWS_AS(Tensor::zeros({1, 1, 1, 1, 1, 1}), std::invalid_argument);
  REQUIRE_THROWS_WITH(check_same_shape("add", Shape{2, 3}, Shape{3, 2}),
                      Catch::Contains("(2, 3)") && Catch::Contains("(3, 2)"));
}

TEST_CASE("tensor: views share storage; strided copy is in logical order", "[tensor]") {
  Tensor t = Tensor::from_vector({2, 3}, {0, 1, 2, 3, 4, 5});
  // transpose view: shape (3, 2), strides (1, 3)
  Tensor tt = make_view(t, Shape{3, 2}, {1, 3, 0, 0, 0}, 0);
  REQUIRE_FALSE(tt.is_contiguous());
  REQUIRE(tt.at({2, 1}) == 5.0f);
  REQUIRE(tt.to_vector() == std::vector<float>{0, 3, 1, 4, 2, 5});
  t.data()[1] = 10.0f;
  REQUIRE(tt.at({1, 0}) == 10.0f);
  Tensor c = tt.contiguous();
  REQUIRE(c.is_contiguous());
  REQUIRE(c.to_vector() == std::vector<float>{0, 3, 10, 4, 2, 5});
}

TEST_CASE("allocator: freed blocks are reused and accounted", "[tensor]") {
  allocator_release_cache();
  const size_t live0 = allocator_stats().live_bytes;
  float* p;
  {
    Tensor a = Tensor::empty({1 << 20});
    p = a.data();
    REQUIRE(allocator_stats().live_bytes >= live0 + (4u << 20));
  }
  REQUIRE(allocator_stats().live_bytes == live0);
  Tensor b = Tensor::empty({1 << 20});
#ifndef GENUDC_NO_ALLOC_CACHE
  REQUIRE(b.data() == p);  // same block, no fresh page faults
#endif
}

TEST_CASE("rng: seeded, reproducible, sane moments", "[tensor]") {
  Rng a(42), b(42), c(43);
  REQUIRE(a.next_u64() == b.next_u64());
  REQUIRE(a.next_u64() != c.next_u64());
  double s = 0, s2 = 0;
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    double x = a.normal();
    s += x;
    s2 += x * x;
  }
  REQUIRE(std::abs(s / n) < 0.01);
  REQUIRE(std::abs(s2 / n - 1.0) < 0.02);
  for (int i = 0; i < 1000; ++i) REQUIRE(a.below(7) < 7);
  auto st = a.state();
  float u1 = a.uniform();
  a.set_state(st);
  REQUIRE(a.uniform() == u1);
}

// A hand-written op for testing the tape without the op library: y = x * k (elementwise scale).
static Tensor scale_for_test(const Tensor& x, float k) {
  Tensor y = Tensor::empty(x.shape());
  for (int64_t i = 0; i < x.numel(); ++i) y.data()[i] = x.data()[i] * k;
  if (needs_grad({&x}))
    record(y, "scale_for_test", {x}, [x, k](const Tensor& g) {
      Tensor gx = Tensor::empty(x.shape());
      for (int64_t i = 0; i < x.numel(); ++i) gx.data()[i] = g.data()[i] * k;
      accumulate_grad(x, gx);
    });
  return y;
}

// w = a + b for same-shape tensors, to build a fan-out graph. Its backward needs no values: GradRefs.
static Tensor add_for_test(const Tensor& a, const Tensor& b) {
  Tensor w = Tensor::empty(a.shape());
  for (int64_t i = 0; i < a.numel(); ++i) w.data()[i] = a.data()[i] + b.data()[i];
  if (needs_grad({&a, &b}))
    record(w, "add_for_test", {a, b}, [a = GradRef(a), b = GradRef(b)](const Tensor& g) {
      if (a.requires_grad()) accumulate_grad(a, g);
      if (b.requires_grad()) accumulate_grad(b, g);
    });
  return w;
}

TEST_CASE("autograd: chain rule through a shared intermediate (fan-out)", "[autograd]") {
  Tensor x = Tensor::from_vector({3}, {1, 2, 3}).set_requires_grad();
  Tensor y = scale_for_test(x, 2.0f);
  Tensor w = add_for_test(scale_for_test(y, 3.0f), scale_for_test(y, 5.0f));  // w = 16 x
  REQUIRE(y.grad_fn() != nullptr);
  w.backward(Tensor::from_vector({3}, {1, 2, 3}));
  REQUIRE(x.grad().to_vector() == std::vector<float>{16, 32, 48});
  REQUIRE_FALSE(y.grad().defined());  // intermediate gradients are dropped
}

TEST_CASE("autograd: second backward through a freed graph throws", "[autograd]") {
  Tensor x = Tensor::from_vector({2}, {1, 2}).set_requires_grad();
  Tensor y = scale_for_test(x, 2.0f);
  Tensor z = scale_for_test(y, 1.0f);
  z.backward(Tensor::ones({2}));
  REQUIRE_THROWS_WITH(z.backward(Tensor::ones({2})), Catch::Contains("already freed"));
}

TEST_CASE("autograd: backward accumulates into a leaf; no_grad records nothing", "[autograd]") {
  Tensor x = Tensor::from_vector({2}, {1, 2}).set_requires_grad();
  x.set_grad(Tensor::from_vector({2}, {10, 20}));
  scale_for_test(x, 3.0f).backward(Tensor::ones({2}));
  REQUIRE(x.grad().to_vector() == std::vector<float>{13, 23});
  {
    NoGradGuard ng;
    Tensor y = scale_for_test(x, 3.0f);
    REQUIRE_FALSE(y.requires_grad());
  }
  REQUIRE(grad_enabled());
}

TEST_CASE("autograd: the leaf-final hook reports each leaf once, when nothing more adds to its gradient", "[autograd]") {
  Tensor a = Tensor::from_vector({2}, {1, 2}).set_requires_grad();
  Tensor b = Tensor::from_vector({2}, {3, 4}).set_requires_grad();
  Tensor unused = Tensor::from_vector({2}, {5, 6}).set_requires_grad();
  // w = (6 a + b) + a: a is reached twice, by the first node to run and by the last one.
  Tensor w = add_for_test(add_for_test(scale_for_test(scale_for_test(a, 2.0f), 3.0f), b), a);
  std::vector<const TensorImpl*> reported;
  std::vector<std::vector<float>> grad_then;  // each leaf's gradient when it was reported
  int calls = 0, b_call = -1, a_call = -1;
  run_backward(w, Tensor::ones({2}), [&](const std::vector<Tensor>& final_leaves) {
    for (const Tensor& t : final_leaves) {
      reported.push_back(t.impl());
      grad_then.push_back(t.grad().to_vector());
      (t.impl() == a.impl() ? a_call : b_call) = calls;
    }
    ++calls;
  });
  REQUIRE(calls == 4);  // after each node
  REQUIRE(reported.size() == 2);  // a and b once each, `unused` never
  REQUIRE(b_call == 1);           // after the inner add, before the two scales ran
  REQUIRE(a_call == 3);           // only after its last consumer
  for (size_t i = 0; i < reported.size(); ++i)
    REQUIRE(grad_then[i] == (reported[i] == a.impl() ? a : b).grad().to_vector());
  REQUIRE(a.grad().to_vector() == std::vector<float>{7, 7});
  REQUIRE_FALSE(unused.grad().defined());
}

TEST_CASE("allocator: a freed block serves smaller requests, and its pieces merge again", "[tensor]") {
#ifndef GENUDC_NO_ALLOC_CACHE
  allocator_release_cache();
  auto held = [] { return allocator_stats().live_bytes + allocator_stats().cached_bytes; };
  { Tensor a = Tensor::empty({1 << 20}); }  // 4 MiB, then free
  const size_t after_a = held();
  {
    const Tensor b = Tensor::empty({1 << 19}), c = Tensor::empty({1 << 19});  // 2 x 2 MiB: no new memory
    REQUIRE(held() == after_a);
  }
  {
    const Tensor d = Tensor::empty({1 << 20});  // the halves merged back: 4 MiB in one piece again
    REQUIRE(held() == after_a);
    const Tensor e = Tensor::empty({(1 << 18) + 5});  // rounded up to 64 bytes, nothing more
    REQUIRE(e.impl()->storage->capacity_bytes == size_t((1 << 18) + 16) * sizeof(float));
  }
  allocator_release_cache();  // the whole segments nothing uses go back to the OS
  REQUIRE(held() <= after_a - (4u << 20));
#endif
}

TEST_CASE("autograd: saved buffers are released after backward", "[autograd]") {
  Tensor x = Tensor::ones({1 << 18}).set_requires_grad();
  const size_t before = allocator_stats().live_bytes;
  {
    Tensor y = scale_for_test(x, 2.0f);
    Tensor z = scale_for_test(y, 2.0f);
    z.backward(Tensor::ones(z.shape()));
  }
  // only x.grad (1 MiB) remains beyond what existed before
  REQUIRE(allocator_stats().live_bytes == before + (size_t(1) << 20));
}

TEST_CASE("autograd: an op output's values go with its last handle, unless a backward saved them", "[autograd]") {
  Tensor x = Tensor::ones({1 << 18}).set_requires_grad();  // 1 MiB
  constexpr size_t kMiB = size_t(1) << 20;
  const size_t before = allocator_stats().live_bytes;
  Tensor w, kept, view;
  {
    const Tensor y = scale_for_test(x, 2.0f);  // add_for_test only routes y's gradient
    w = add_for_test(y, y);
    const Tensor z = scale_for_test(x, 3.0f);  // scale_for_test saves its input: z stays
    kept = scale_for_test(z, 1.0f);
    view = scale_for_test(x, 5.0f).detach();  // a view keeps the values it shows
    REQUIRE(allocator_stats().live_bytes == before + 5 * kMiB);
  }
  REQUIRE(allocator_stats().live_bytes == before + 4 * kMiB);  // y went: w, z, kept, view's values
  REQUIRE(view.to_vector()[7] == 5.0f);
  w.backward(Tensor::ones(w.shape()));  // through y's graph node, whose values are gone
  REQUIRE(x.grad().to_vector()[0] == 4.0f);
  kept.backward(Tensor::ones(kept.shape()));  // reads the saved z
  REQUIRE(x.grad().to_vector()[0] == 7.0f);
}

TEST_CASE("safetensors: round trip and validation", "[io]") {
  const std::string path = "test_st_roundtrip.safetensors";
  SafeTensors st;
  std::vector<float> f = {1.5f, -2.0f, 3.25f, 0.0f, 7.0f, 8.0f};
  std::vector<uint8_t> u = {0, 1, 1};
  st.add("V", DType::F32, {2, 3}, f.data());
  st.add("F", DType::U8, {3}, u.data());
  st.metadata["resolution"] = "64";
  save_safetensors(path, st);
  SafeTensors r = load_safetensors(path);
  REQUIRE(r.meta("resolution") == "64");
  const StTensor& v = r.get("V", DType::F32, {2, 3});
  REQUIRE(std::vector<float>(v.f32(), v.f32() + 6) == f);
  REQUIRE_THROWS_WITH(r.get("V", DType::U8), Catch::Contains("dtype F32"));
  REQUIRE_THROWS_WITH(r.get("V", DType::F32, {3, 2}), Catch::Contains("(2, 3)"));
  REQUIRE_THROWS_WITH(r.get("W", DType::F32), Catch::Contains("missing tensor 'W'"));

  std::vector<uint8_t> bytes = read_file_bytes(path);
  std::vector<uint8_t> cut(bytes.begin(), bytes.end() - 5);
  REQUIRE_THROWS_WITH(parse_safetensors(cut, "cut.udc"), Catch::StartsWith("cut.udc: "));
  std::vector<uint8_t> bad = bytes;
  bad[0] = 0xff;  // header length beyond the file
  REQUIRE_THROWS_WITH(parse_safetensors(bad, "bad.udc"), Catch::Contains("header length"));
  REQUIRE_THROWS_WITH(parse_safetensors({1, 2, 3}, "tiny.udc"), Catch::Contains("truncated"));
  std::remove(path.c_str());
}

// A header of one F32 tensor "t" of shape `shape` at `offsets`, 8 data bytes.
static std::vector<uint8_t> safetensors_with(const std::string& shape, const std::string& offsets) {
  const std::string h = R"({"t":{"dtype":"F32","shape":)" + shape + R"(,"data_offsets":)" + offsets + "}}";
  std::vector<uint8_t> b(8 + h.size() + 8, 0);
  for (int i = 0; i < 8; ++i) b[size_t(i)] = uint8_t(uint64_t(h.size()) >> (8 * i));
  std::copy(h.begin(), h.end(), b.begin() + 8);
  return b;
}

TEST_CASE("safetensors: shapes and offsets must be integers in range (floats, huge or negative are errors)", "[io]") {
  REQUIRE(parse_safetensors(safetensors_with("[2]", "[0,8]"), "ok.st").get("t", DType::F32, {2}).f32()[0] == 0.f);
  // found by the checkpoint fuzzer: a float offset beyond uint64 was converted unchecked (undefined behaviour)
  for (const auto& [shape, offsets, says] : std::vector<std::tuple<std::string, std::string, std::string>>{
           {"[2]", "[0,8e+32]", "data_offsets: expected an integer, got 8e+32"},
           {"[2]", "[0.0,8]", "data_offsets: expected an integer"},
           {"[2]", "[-8,8]", "data_offsets: out of range"},
           {"[2.5]", "[0,8]", "shape: expected an integer, got 2.5"},
           {"[1e300]", "[0,8]", "shape: expected an integer"},
           {"[18446744073709551615]", "[0,8]", "shape: out of range"},
           {"2", "[0,8]", "shape: expected an array of integers"}}) {
    INFO(shape << " " << offsets);
    REQUIRE_THROWS_WITH(parse_safetensors(safetensors_with(shape, offsets), "bad.st"),
                        Catch::StartsWith("bad.st: ") && Catch::Contains("tensor 't'") && Catch::Contains(says));
  }
}

TEST_CASE("threads: counts outside 1..kMaxThreads are refused with the range, set_num_threads clamps", "[tensor][threads]") {
  REQUIRE(thread_count_problem(1).empty());
  REQUIRE(thread_count_problem(kMaxThreads).empty());
  for (long long bad : {0LL, -3LL, (long long)kMaxThreads + 1, 1LL << 40}) {
    INFO(bad);
    REQUIRE_THAT(thread_count_problem(bad), Catch::Contains("1.." + std::to_string(kMaxThreads)) &&
                                                Catch::Contains(std::to_string(bad)));
  }
  const int saved = num_threads();
  set_num_threads(1 << 30);  // no parallel region runs before the restore
  REQUIRE(num_threads() == kMaxThreads);
  set_num_threads(saved);
}

TEST_CASE("threads: SerialIfSmall runs small work on one thread and restores the count", "[tensor][threads]") {
  const int saved = num_threads();
  set_num_threads(2);
  auto team = [] {  // threads of the next parallel region
    int n = 0;
#pragma omp parallel
#pragma omp single
    n = omp_get_num_threads();
    return n;
  };
  {
    const SerialIfSmall serial(kSerialWork / 2);
    REQUIRE(num_threads() == 1);
    REQUIRE(team() == 1);
  }
  REQUIRE(num_threads() == 2);
  {
    const SerialIfSmall serial(kSerialWork * 2);  // large work: unchanged
    REQUIRE(num_threads() == 2);
  }
  REQUIRE(num_threads() == 2);
  set_num_threads(saved);
}

TEST_CASE("threads: SpinPolicy spins long while the run delay is small and backs off when it is not", "[tensor][threads]") {
  SpinPolicy policy;
  const long long w = kSpinWindowNs;
  long long t = 0;
  auto window = [&](long long delay) { return policy.update(t += w, delay); };
  REQUIRE(policy.update(t, 0) == kShortSpinCount);  // the first call only starts the window
  REQUIRE(window(0) == kLongSpinCount);             // a quiet window: long
  REQUIRE(window(w / kSpinDelayShare) == kLongSpinCount);  // a delay of 1/kSpinDelayShare still counts as quiet
  REQUIRE(window(w / kSpinDelayShare + 1) == kShortSpinCount);  // contended: short for 2 * the minimum back-off
  long long quiet = 0;  // quiet windows until the long count is back
  while (window(0) == kShortSpinCount) ++quiet;
  REQUIRE(quiet == 2 * kSpinBackoffMinNs / w - 1);
  // Contended again at the long count: the hold doubles each time, up to the maximum.
  for (long long hold = 4 * kSpinBackoffMinNs; hold <= 2 * kSpinBackoffMaxNs; hold *= 2) {
    REQUIRE(window(w) == kShortSpinCount);
    quiet = 0;
    while (window(0) == kShortSpinCount) ++quiet;
    REQUIRE(quiet == std::min(hold, kSpinBackoffMaxNs) / w - 1);
  }
  // Contended while short: the hold restarts from that window (no doubling).
  REQUIRE(window(0) == kLongSpinCount);  // a quiet window at the long count resets the back-off
  REQUIRE(window(w) == kShortSpinCount);
  REQUIRE(window(0) == kShortSpinCount);
  REQUIRE(window(w) == kShortSpinCount);
  quiet = 0;
  while (window(0) == kShortSpinCount) ++quiet;
  REQUIRE(quiet == 2 * kSpinBackoffMinNs / w - 1);
}
