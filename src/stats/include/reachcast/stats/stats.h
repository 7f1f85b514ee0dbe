// Statistics of the motion analysis (paper: Table 1, one-way ANOVA, Tukey HSD), and the paired
// comparison of two models on one test split (McNemar's exact test).
// Distributions: Boost.Math (F), and the studentized range, which no C++ library here
// offers, by numerical integration (Boost.Math quadrature); checked against
// scipy.stats.studentized_range.
#pragma once

#include <string>
#include <vector>

namespace reachcast::stats {

struct Descriptive {
  size_t n = 0;
  double mean = 0, median = 0, max = 0, min = 0, sd = 0;  // sd: sample (n - 1)
};
Descriptive Describe(std::vector<double> values);

// Quantile q in [0, 1] with linear interpolation between order statistics (numpy's default);
// 0 for no values.
double Quantile(std::vector<double> values, double q);

// Latencies (ms, or any unit): count, mean, SD, median, 99th percentile and maximum.
struct LatencySummary {
  size_t n = 0;
  double mean = 0, sd = 0, p50 = 0, p99 = 0, max = 0;
};
LatencySummary SummarizeLatency(const std::vector<double>& values);

struct AnovaResult {
  double f = 0;
  int df_between = 0, df_within = 0;
  double p = 1;
  double ss_between = 0, ss_within = 0, ms_within = 0;
};
// One-way ANOVA over groups (each with at least one value; at least two groups and N > k).
AnovaResult OneWayAnova(const std::vector<std::vector<double>>& groups);

// Studentized range distribution of k means with df degrees of freedom (df = infinity when
// df <= 0): CDF, survival function and quantile.
double StudentizedRangeCdf(double q, int k, double df);
double StudentizedRangeSf(double q, int k, double df);
double StudentizedRangeQuantile(double p, int k, double df);

struct TukeyPair {
  int i = 0, j = 0;
  double mean_diff = 0;  // mean_i - mean_j
  double p_adj = 1;
  double ci_low = 0, ci_high = 0;
  bool reject = false;
};
struct TukeyResult {
  double alpha = 0.05;
  double q_critical = 0;
  std::vector<TukeyPair> pairs;  // i < j, in order
  const TukeyPair& Pair(int i, int j) const;
};
// Tukey's honestly significant difference (Tukey-Kramer for unequal sizes), as
// scipy.stats.tukey_hsd computes it.
TukeyResult TukeyHsd(const std::vector<std::vector<double>>& groups, double alpha = 0.05);

// Two classifiers decided the same cases: the exact (binomial) McNemar test of whether they
// are equally accurate, from the cases only the first got right (`only_a`) and only the second
// (`only_b`); the cases both got right or both wrong say nothing about which is better. The
// two-sided p-value min(1, 2 P(X <= min(only_a, only_b))), X ~ Binomial(only_a + only_b, 1/2),
// as scipy.stats.binomtest gives it (Dietterich 1998, Neural Computation 10(7), recommends it
// for comparing two learners on one test set); 1 with no such case. Counts are never negative
// (RC_CHECK).
double McNemarExact(int only_a, int only_b);

}  // namespace reachcast::stats
