// Command-line handling shared by the three tools: `tool CASE.toml [--out DIR] [options]`.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <map>
#include <set>
#include <string>
#include <vector>

#ifndef SPH_VERSION
#define SPH_VERSION "0.0.0"
#endif

namespace cli {

struct Args {
  std::string case_file;
  std::string out = "out";
  std::map<std::string, std::string> options; // --key value
  std::set<std::string> flags;                // --flag
};

struct Spec {
  const char *tool;
  const char *summary;
  std::vector<std::pair<std::string, std::string>> options; // "--key VALUE" -> help
  std::vector<std::pair<std::string, std::string>> flags;   // "--flag" -> help
};

inline void usage(const Spec &s, std::FILE *to) {
  std::fprintf(to, "%s %s: %s\n\nusage: %s CASE.toml [--out DIR] [options]\n\n", s.tool,
               SPH_VERSION, s.summary, s.tool);
  std::fprintf(to, "  %-22s %s\n", "--out DIR", "folder to read from and write to (default: out)");
  for (auto &[k, h] : s.options)
    std::fprintf(to, "  %-22s %s\n", k.c_str(), h.c_str());
  for (auto &[k, h] : s.flags)
    std::fprintf(to, "  %-22s %s\n", k.c_str(), h.c_str());
  std::fprintf(to, "  %-22s %s\n  %-22s %s\n", "--help", "this text", "--version",
               "print the version");
}

/// Exits 2 if `option` was given together with any of `others`, which do not apply with it.
inline void refuse_with(const Args &a, const Spec &s, const std::string &option,
                        const std::vector<std::string> &others, const char *why) {
  if (!a.options.count(option) && !a.flags.count(option))
    return;
  for (const std::string &o : others)
    if (a.options.count(o) || a.flags.count(o)) {
      std::fprintf(stderr, "%s: %s and %s do not go together: %s\n", s.tool, option.c_str(),
                   o.c_str(), why);
      std::exit(2);
    }
}

/// Parses argv; exits on --help / --version / errors.
inline Args parse(int argc, char **argv, const Spec &s) {
  Args a;
  bool out_given = false; // an option with a value given twice is refused: which one counts?
  auto option_name = [](const std::string &k) { return k.substr(0, k.find(' ')); };
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--help" || arg == "-h") {
      usage(s, stdout);
      std::exit(0);
    }
    if (arg == "--version") {
      std::printf("%s %s\n", s.tool, SPH_VERSION);
      std::exit(0);
    }
    if (arg == "--out") {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "%s: --out needs a folder\n", s.tool);
        std::exit(2);
      }
      if (out_given) {
        std::fprintf(stderr, "%s: --out given twice ('%s' and '%s')\n", s.tool, a.out.c_str(),
                     argv[i + 1]);
        std::exit(2);
      }
      out_given = true;
      a.out = argv[++i];
      continue;
    }
    if (arg.rfind("--", 0) == 0) {
      bool known = false;
      for (auto &[k, h] : s.options)
        if (option_name(k) == arg) {
          if (i + 1 >= argc) {
            std::fprintf(stderr, "%s: %s needs a value\n", s.tool, arg.c_str());
            std::exit(2);
          }
          if (const auto was = a.options.find(arg); was != a.options.end()) {
            std::fprintf(stderr, "%s: %s given twice ('%s' and '%s')\n", s.tool, arg.c_str(),
                         was->second.c_str(), argv[i + 1]);
            std::exit(2);
          }
          a.options[arg] = argv[++i];
          known = true;
        }
      for (auto &[k, h] : s.flags)
        if (k == arg) {
          a.flags.insert(arg);
          known = true;
        }
      if (!known) {
        std::fprintf(stderr, "%s: unknown option %s (see --help)\n", s.tool, arg.c_str());
        std::exit(2);
      }
      continue;
    }
    if (!a.case_file.empty()) {
      std::fprintf(stderr, "%s: one case file only, got '%s' and '%s'\n", s.tool,
                   a.case_file.c_str(), arg.c_str());
      std::exit(2);
    }
    a.case_file = arg;
  }
  if (a.case_file.empty()) {
    usage(s, stderr);
    std::exit(2);
  }
  return a;
}

inline std::string duration(double s) {
  char buf[64];
  if (s < 60)
    std::snprintf(buf, sizeof buf, "%.1fs", s);
  else if (s < 3600)
    std::snprintf(buf, sizeof buf, "%dm%02ds", int(s / 60), int(s) % 60);
  else
    std::snprintf(buf, sizeof buf, "%dh%02dm", int(s / 3600), int(s / 60) % 60);
  return buf;
}

} // namespace cli
