// genudc Rng: a seeded xoshiro256** generator owned by the caller (no global state), so a seed
// reproduces a run. Its whole state is 4 words, saved in checkpoints to resume exactly.
#pragma once
#include <array>
#include <cstdint>

namespace genudc {

class Rng {
 public:
  explicit Rng(uint64_t seed = 0) { seed_with(seed); }
  void seed_with(uint64_t seed);
  uint64_t next_u64();
  float uniform();                    // [0, 1)
  float uniform(float lo, float hi);  // [lo, hi)
  double uniform_double();            // [0, 1), 53 bits
  float normal();                     // N(0, 1), Box-Muller in double (no cached spare: state is just s_)
  uint64_t below(uint64_t n);         // uniform integer in [0, n), n > 0
  std::array<uint64_t, 4> state() const { return s_; }
  void set_state(const std::array<uint64_t, 4>& s) { s_ = s; }

 private:
  std::array<uint64_t, 4> s_{};
};

// A rotation uniform over SO(3) (a normalised Gaussian quaternion, 4 normal() draws), row-major 3x3.
std::array<double, 9> random_rotation(Rng& rng);

}  // namespace genudc
