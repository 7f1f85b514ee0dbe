// The analysis' statistics (stats.h): descriptive statistics, the one-way ANOVA, the studentized
// range distribution and Tukey's HSD.
#include "reachcast/stats/stats.h"

#include <algorithm>
#include <boost/math/distributions/binomial.hpp>
#include <boost/math/distributions/fisher_f.hpp>
#include <boost/math/distributions/normal.hpp>
#include <boost/math/quadrature/gauss.hpp>
#include <boost/math/special_functions/gamma.hpp>
#include <cmath>
#include <limits>

#include "reachcast/core/error.h"

namespace reachcast::stats {

Descriptive Describe(std::vector<double> v) {
  Descriptive d;
  d.n = v.size();
  if (v.empty()) return d;
  std::sort(v.begin(), v.end());
  double s = 0;
  for (double x : v) s += x;
  d.mean = s / v.size();
  double q = 0;
  for (double x : v) q += (x - d.mean) * (x - d.mean);
  d.sd = v.size() > 1 ? std::sqrt(q / (v.size() - 1)) : 0.0;
  d.min = v.front();
  d.max = v.back();
  const size_t m = v.size() / 2;
  d.median = v.size() % 2 ? v[m] : 0.5 * (v[m - 1] + v[m]);
  return d;
}

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double pos = std::clamp(q, 0.0, 1.0) * (v.size() - 1);
  const size_t lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(v.size() - 1, lo + 1);
  return v[lo] + (pos - lo) * (v[hi] - v[lo]);
}

AnovaResult OneWayAnova(const std::vector<std::vector<double>>& groups) {
  RC_CHECK(groups.size() >= 2, "ANOVA needs at least two groups");
  AnovaResult r;
  size_t n = 0;
  double grand = 0;
  for (const auto& g : groups) {
    RC_CHECK(!g.empty(), "ANOVA group without values");
    for (double x : g) grand += x;
    n += g.size();
  }
  grand /= n;
  for (const auto& g : groups) {
    double m = 0;
    for (double x : g) m += x;
    m /= g.size();
    r.ss_between += g.size() * (m - grand) * (m - grand);
    for (double x : g) r.ss_within += (x - m) * (x - m);
  }
  const int k = static_cast<int>(groups.size());
  RC_CHECK(static_cast<int>(n) > k, "ANOVA needs more values than groups");
  r.df_between = k - 1;
  r.df_within = static_cast<int>(n) - k;
  r.ms_within = r.ss_within / r.df_within;
  const double ms_between = r.ss_between / r.df_between;
  if (r.ms_within <= 0) {
    r.f = ms_between > 0 ? std::numeric_limits<double>::infinity() : 0.0;
    r.p = ms_between > 0 ? 0.0 : 1.0;
    return r;
  }
  r.f = ms_between / r.ms_within;
  boost::math::fisher_f_distribution<double> dist(r.df_between, r.df_within);
  r.p = boost::math::cdf(boost::math::complement(dist, r.f));
  return r;
}

namespace {

// Fixed Gauss-Legendre rules on equal pieces: the integrands are smooth, so this is both
// accurate (checked against scipy to 1e-9) and fast enough for quantile searches.
using GL = boost::math::quadrature::gauss<double, 40>;

template <typename F>
double Pieces(F f, double a, double b, int pieces) {
  double total = 0;
  for (int i = 0; i < pieces; ++i) total += GL::integrate(f, a + (b - a) * i / pieces, a + (b - a) * (i + 1) / pieces);
  return total;
}

// P(range of k standard normals < w).
double RangeCdf(double w, int k) {
  if (w <= 0) return 0.0;
  auto f = [&](double z) {
    const double phi = std::exp(-0.5 * z * z) / std::sqrt(2 * M_PI);
    const double d = 0.5 * (std::erfc(-z / M_SQRT2) - std::erfc(-(z - w) / M_SQRT2));
    return phi * std::pow(std::max(0.0, d), k - 1);
  };
  return std::min(1.0, k * Pieces(f, -9.0, w + 9.0, 8));
}

// P(range >= w), computed without cancellation for the small p-values of the tail:
// k * int phi(z) [Phi(z)^(k-1) - (Phi(z) - Phi(z - w))^(k-1)] dz (the largest of k values
// is at z and some other lies more than w below it), since k * int phi Phi^(k-1) = 1.
double RangeSf(double w, int k) {
  if (w <= 0) return 1.0;
  auto g = [&](double z) {
    const double big = 0.5 * std::erfc(-z / M_SQRT2);
    if (big <= 0) return 0.0;
    const double low = 0.5 * std::erfc(-(z - w) / M_SQRT2);
    const double ratio = std::min(1.0, low / big);
    // big^(k-1) - (big - low)^(k-1) = big^(k-1) * (1 - (1 - low/big)^(k-1)).
    const double term = -std::expm1((k - 1) * std::log1p(-ratio));
    const double phi = std::exp(-0.5 * z * z) / std::sqrt(2 * M_PI);
    return phi * std::pow(big, k - 1) * term;
  };
  return std::clamp(k * Pieces(g, -9.0, w + 9.0, 8), 0.0, 1.0);
}

// Integrates h(q s) against the density of s = sqrt(chi^2_df / df).
template <typename H>
double OverScale(double q, double df, H h) {
  if (df <= 0 || df > 1e7) return h(q);
  const double log_norm = 0.5 * df * std::log(df) - boost::math::lgamma(0.5 * df) - (0.5 * df - 1.0) * std::log(2.0);
  auto density = [&](double s) {
    if (s <= 0) return 0.0;
    return std::exp(log_norm + (df - 1.0) * std::log(s) - 0.5 * df * s * s);
  };
  // s has mean about 1 and SD about 1/sqrt(2 df): integrate over +-12 SD (wider for small df).
  const double sd = 1.0 / std::sqrt(2.0 * df);
  const double lo = std::max(0.0, 1.0 - 12.0 * sd), hi = 1.0 + 12.0 * sd + (df < 10 ? 20.0 : 0.0);
  auto f = [&](double s) { return density(s) * h(q * s); };
  return Pieces(f, lo, hi, df < 10 ? 24 : 8);
}

}  // namespace

double StudentizedRangeCdf(double q, int k, double df) {
  RC_CHECK(k >= 2, "studentized range needs k >= 2");
  if (q <= 0) return 0.0;
  return std::clamp(OverScale(q, df, [k](double w) { return RangeCdf(w, k); }), 0.0, 1.0);
}

double StudentizedRangeSf(double q, int k, double df) {
  RC_CHECK(k >= 2, "studentized range needs k >= 2");
  if (q <= 0) return 1.0;
  return std::clamp(OverScale(q, df, [k](double w) { return RangeSf(w, k); }), 0.0, 1.0);
}

double StudentizedRangeQuantile(double p, int k, double df) {
  RC_CHECK(p > 0 && p < 1, "quantile needs 0 < p < 1");
  double lo = 0.0, hi = 1.0;
  while (StudentizedRangeCdf(hi, k, df) < p) hi *= 2.0;
  for (int it = 0; it < 80 && hi - lo > 1e-12 * hi; ++it) {
    const double mid = 0.5 * (lo + hi);
    (StudentizedRangeCdf(mid, k, df) < p ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

const TukeyPair& TukeyResult::Pair(int i, int j) const {
  for (const TukeyPair& p : pairs) {
    if ((p.i == i && p.j == j) || (p.i == j && p.j == i)) return p;
  }
  RC_CHECK(false, "no such Tukey pair");
  return pairs.front();
}

TukeyResult TukeyHsd(const std::vector<std::vector<double>>& groups, double alpha) {
  const AnovaResult a = OneWayAnova(groups);
  const int k = static_cast<int>(groups.size());
  std::vector<double> means;
  for (const auto& g : groups) {
    double m = 0;
    for (double x : g) m += x;
    means.push_back(m / g.size());
  }
  TukeyResult r;
  r.alpha = alpha;
  r.q_critical = StudentizedRangeQuantile(1.0 - alpha, k, a.df_within);
  for (int i = 0; i < k; ++i) {
    for (int j = i + 1; j < k; ++j) {
      TukeyPair p;
      p.i = i;
      p.j = j;
      p.mean_diff = means[i] - means[j];
      const double se = std::sqrt(0.5 * a.ms_within * (1.0 / groups[i].size() + 1.0 / groups[j].size()));
      const double q = se > 0 ? std::abs(p.mean_diff) / se : std::numeric_limits<double>::infinity();
      p.p_adj = std::isfinite(q) ? StudentizedRangeSf(q, k, a.df_within) : 0.0;
      p.ci_low = p.mean_diff - r.q_critical * se;
      p.ci_high = p.mean_diff + r.q_critical * se;
      p.reject = p.p_adj < alpha;
      r.pairs.push_back(p);
    }
  }
  return r;
}

LatencySummary SummarizeLatency(const std::vector<double>& values) {
  const Descriptive d = Describe(values);
  LatencySummary s;
  s.n = d.n;
  s.mean = d.mean;
  s.sd = d.sd;
  s.p50 = d.median;
  s.p99 = Quantile(values, 0.99);
  s.max = d.max;
  return s;
}

double McNemarExact(int only_a, int only_b) {
  RC_CHECK(only_a >= 0 && only_b >= 0, "McNemar: negative counts");
  const int n = only_a + only_b;
  if (n == 0) return 1.0;
  const boost::math::binomial_distribution<double> x(n, 0.5);
  return std::min(1.0, 2.0 * boost::math::cdf(x, std::min(only_a, only_b)));
}

}  // namespace reachcast::stats
