// The synthetic world's hot kernels against what they replaced: exhaustive SIFT nearest neighbours
// (exact integers vs the float distance matrix, per image pair of n x n features) and the 8-bit
// sRGB encoding (table vs formula, per value).
#include <cstdint>
#include <limits>
#include <random>
#include <vector>

#include <benchmark/benchmark.h>
#include <Eigen/Core>

#include "sim/descriptor_neighbours.h"
#include "sim/srgb.h"

namespace scanmerge::sim {
namespace {

// SIFT-like: two thirds of the entries zero, the rest up to 200.
std::vector<uint8_t> RandomDescriptors(int count, uint32_t seed) {
  std::mt19937 rng(seed);
  std::vector<uint8_t> bytes(static_cast<size_t>(count) * kSiftDescriptorSize);
  for (uint8_t& v : bytes) v = (rng() % 3 == 0) ? static_cast<uint8_t>(rng() % 200) : 0;
  return bytes;
}

void BM_DescriptorNeighbours(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const std::vector<uint8_t> a = RandomDescriptors(n, 1), b = RandomDescriptors(n, 2);
  std::vector<NearestDescriptors> of_a, of_b;
  for (auto _ : state) {
    DescriptorNeighbours(a, b, &of_a, &of_b);
    benchmark::DoNotOptimize(of_a.data());
  }
  state.counters["pairs/s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_DescriptorNeighbours)->Arg(800)->Arg(1000)->Unit(benchmark::kMillisecond);

// The matcher before: |a|^2 + |b|^2 - 2 a.b as one float matrix product, then a scan of every row
// and every column for the nearest two.
void BM_FloatDistanceMatrix(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const std::vector<uint8_t> a = RandomDescriptors(n, 1), b = RandomDescriptors(n, 2);
  Eigen::MatrixXf da(kSiftDescriptorSize, n), db(kSiftDescriptorSize, n);
  for (size_t i = 0; i < a.size(); ++i) da.data()[i] = a[i];
  for (size_t i = 0; i < b.size(); ++i) db.data()[i] = b[i];
  std::vector<int> nearest_of_a(n), nearest_of_b(n);
  for (auto _ : state) {
    Eigen::MatrixXf d2 = -2.0f * (da.transpose() * db);
    d2.colwise() += da.colwise().squaredNorm().transpose();
    d2.rowwise() += db.colwise().squaredNorm();
    for (int j = 0; j < n; ++j) d2.col(j).minCoeff(&nearest_of_b[j]);
    for (int i = 0; i < n; ++i) d2.row(i).minCoeff(&nearest_of_a[i]);
    benchmark::DoNotOptimize(nearest_of_a.data());
    benchmark::DoNotOptimize(nearest_of_b.data());
  }
  state.counters["pairs/s"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_FloatDistanceMatrix)->Arg(800)->Arg(1000)->Unit(benchmark::kMillisecond);

std::vector<float> RandomLinear() {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> uniform(0.0f, 1.0f);
  std::vector<float> values(1 << 16);
  for (float& v : values) v = uniform(rng);
  return values;
}

void BM_SrgbByte(benchmark::State& state) {
  const std::vector<float> values = RandomLinear();
  for (auto _ : state) {
    uint32_t sum = 0;
    for (float v : values) sum += SrgbByte(v);
    benchmark::DoNotOptimize(sum);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(values.size()));
}
BENCHMARK(BM_SrgbByte);

void BM_SrgbByteReference(benchmark::State& state) {
  const std::vector<float> values = RandomLinear();
  for (auto _ : state) {
    uint32_t sum = 0;
    for (float v : values) sum += SrgbByteReference(v);
    benchmark::DoNotOptimize(sum);
  }
  state.SetItemsProcessed(state.iterations() * static_cast<int64_t>(values.size()));
}
BENCHMARK(BM_SrgbByteReference);

}  // namespace
}  // namespace scanmerge::sim
