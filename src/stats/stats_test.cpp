// Tests of the statistics against Debian's scipy: quantiles, descriptive statistics, the ANOVA,
// the studentized range and Tukey's HSD.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <sstream>

#include "reachcast/sim/rng.h"
#include "reachcast/stats/stats.h"
#include <fstream>

#include "test_util.h"

namespace reachcast::stats {
namespace {

// Runs a Python snippet under Debian's /usr/bin/python3 (scipy 1.10) and parses its JSON.
nlohmann::json Python(const std::string& code) {
  testing_util::ScratchDir dir("py");
  const std::string path = dir / "oracle.py";
  std::ofstream(path) << code;
  std::string out;
  const int rc = testing_util::RunCommand("/usr/bin/python3 " + path, &out);
  EXPECT_EQ(rc, 0) << out;
  return nlohmann::json::parse(out);
}

std::vector<std::vector<double>> Groups(int k, int n, uint64_t seed) {
  sim::Rng rng(seed);
  std::vector<std::vector<double>> g(k);
  for (int i = 0; i < k; ++i) {
    const int ni = n + (i % 3);  // unequal sizes: Tukey-Kramer
    for (int j = 0; j < ni; ++j) g[i].push_back(1.4 + 0.04 * i * (i % 2 ? -1 : 1) + rng.Normal(0, 0.25));
  }
  return g;
}

std::string ToPython(const std::vector<std::vector<double>>& g) {
  std::ostringstream s;
  s.precision(17);
  s << "[";
  for (const auto& v : g) {
    s << "[";
    for (double x : v) s << x << ",";
    s << "],";
  }
  s << "]";
  return s.str();
}

TEST(Describe, Table1Columns) {
  Descriptive d = Describe({1.0, 3.0, 2.0, 4.0});
  EXPECT_EQ(d.n, 4u);
  EXPECT_DOUBLE_EQ(d.mean, 2.5);
  EXPECT_DOUBLE_EQ(d.median, 2.5);
  EXPECT_DOUBLE_EQ(d.min, 1.0);
  EXPECT_DOUBLE_EQ(d.max, 4.0);
  EXPECT_NEAR(d.sd, std::sqrt(5.0 / 3.0), 1e-12);
}

TEST(Quantile, InterpolatesLikeNumpy) {
  EXPECT_DOUBLE_EQ(Quantile({3.0, 1.0, 2.0, 4.0}, 0.5), 2.5);
  EXPECT_DOUBLE_EQ(Quantile({1.0, 2.0, 3.0, 4.0, 5.0}, 0.95), 4.8);  // numpy.quantile: 4.8
  EXPECT_DOUBLE_EQ(Quantile({7.0}, 0.3), 7.0);
  EXPECT_DOUBLE_EQ(Quantile({}, 0.5), 0.0);
}

TEST(StudentizedRange, MatchesScipyIncludingTheFarTail) {
  const std::vector<std::tuple<double, int, double>> cases = {
      {3.5, 9, 1529}, {4.39, 9, 1529}, {6.0, 9, 1529}, {8.0, 9, 1529}, {1.0, 9, 30},
      {3.0, 3, 10},   {5.0, 5, 20},    {2.0, 2, 5},    {7.5, 9, 100},  {4.0, 9, 0}};
  std::ostringstream code;
  code << "import json\nfrom scipy.stats import studentized_range as sr\nimport numpy as np\nout=[]\n";
  for (auto [q, k, df] : cases) {
    code << "out.append([float(sr.cdf(" << q << "," << k << "," << (df > 0 ? df : 1e9) << ")), float(sr.sf(" << q << ","
         << k << "," << (df > 0 ? df : 1e9) << "))])\n";
  }
  code << "print(json.dumps(out))\n";
  const auto ref = Python(code.str());
  for (size_t i = 0; i < cases.size(); ++i) {
    auto [q, k, df] = cases[i];
    const double cdf = StudentizedRangeCdf(q, k, df), sf = StudentizedRangeSf(q, k, df);
    EXPECT_NEAR(cdf, ref[i][0].get<double>(), 1e-7) << q << " " << k << " " << df;
    const double rsf = ref[i][1].get<double>();
    EXPECT_NEAR(sf, rsf, 1e-9 + 1e-5 * rsf) << q << " " << k << " " << df;
  }
  // The quantile inverts the CDF.
  const double q95 = StudentizedRangeQuantile(0.95, 9, 1529);
  EXPECT_NEAR(StudentizedRangeCdf(q95, 9, 1529), 0.95, 1e-9);
}

TEST(Anova, EqualsScipyFOneway) {
  const auto g = Groups(9, 40, 5);
  const auto ref = Python("import json\nfrom scipy.stats import f_oneway\nr=f_oneway(*" + ToPython(g) +
                          ")\nprint(json.dumps([float(r.statistic), float(r.pvalue)]))\n");
  const AnovaResult a = OneWayAnova(g);
  EXPECT_NEAR(a.f, ref[0].get<double>(), 1e-6 * std::max(1.0, a.f));
  EXPECT_NEAR(a.p, ref[1].get<double>(), 1e-6);
  EXPECT_EQ(a.df_between, 8);
  EXPECT_EQ(a.df_within, static_cast<int>(9 * 40 + 3 * 3 - 9));
}

TEST(Tukey, EqualsScipyTukeyHsd) {
  const auto g = Groups(9, 30, 9);
  const auto ref =
      Python("import json\nfrom scipy.stats import tukey_hsd\nr=tukey_hsd(*" + ToPython(g) +
             ")\nci=r.confidence_interval(0.95)\nprint(json.dumps({'p': r.pvalue.tolist(), 's': r.statistic.tolist(), "
             "'lo': ci.low.tolist(), 'hi': ci.high.tolist()}))\n");
  const TukeyResult t = TukeyHsd(g);
  ASSERT_EQ(t.pairs.size(), 36u);
  int rejected = 0;
  for (const TukeyPair& p : t.pairs) {
    EXPECT_NEAR(p.mean_diff, ref["s"][p.i][p.j].get<double>(), 1e-12);
    EXPECT_NEAR(p.p_adj, ref["p"][p.i][p.j].get<double>(), 1e-4) << p.i << "," << p.j;
    EXPECT_NEAR(p.ci_low, ref["lo"][p.i][p.j].get<double>(), 1e-6);
    EXPECT_NEAR(p.ci_high, ref["hi"][p.i][p.j].get<double>(), 1e-6);
    rejected += p.reject;
  }
  EXPECT_GT(rejected, 0);
  EXPECT_LT(rejected, 36);
}

// McNemar's exact test equals scipy's two-sided binomial test of the discordant cases, and is
// symmetric in the two models; by hand: 1 against 9 of 10 is 2 (1 + 10) / 1024.
TEST(McNemar, EqualsScipyBinomtestOfTheDiscordantCases) {
  const std::vector<std::pair<int, int>> cases = {{0, 0}, {2, 3}, {0, 6}, {1, 9}, {7, 7}, {3, 20}, {40, 61}, {0, 1}};
  std::ostringstream code;
  code << "import json\nfrom scipy.stats import binomtest\nout=[]\n";
  for (const auto& [a, b] : cases) {
    code << "out.append(1.0 if " << a + b << " == 0 else float(binomtest(" << std::min(a, b) << ", " << a + b
         << ", 0.5).pvalue))\n";
  }
  code << "print(json.dumps(out))\n";
  const auto ref = Python(code.str());
  ASSERT_EQ(ref.size(), cases.size());
  for (size_t i = 0; i < cases.size(); ++i) {
    const auto [a, b] = cases[i];
    EXPECT_NEAR(McNemarExact(a, b), ref[i].get<double>(), 1e-12) << a << " against " << b;
    EXPECT_DOUBLE_EQ(McNemarExact(a, b), McNemarExact(b, a));
  }
  EXPECT_DOUBLE_EQ(McNemarExact(1, 9), 2.0 * 11 / 1024);
  EXPECT_DOUBLE_EQ(McNemarExact(2, 3), 1.0);
  EXPECT_DOUBLE_EQ(McNemarExact(0, 0), 1.0);
}

}  // namespace
}  // namespace reachcast::stats
