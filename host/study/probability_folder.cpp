// probability_files: the probability volumes of a folder, as `classify` (its report.json's
// manifest) or `phantom` (fraction_<tissue>) wrote them, in class order. Every reader of a
// probability folder (render --probs, scene files, surfaces) goes through here, so a folder
// holding an earlier run's maps never mixes them into this one's.
#include <algorithm>
#include <cctype>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "io/io_util.hpp"
#include "voxfuse/errors.hpp"
#include "voxfuse/phantom.hpp"
#include "voxfuse/study.hpp"

namespace voxfuse {

namespace fs = std::filesystem;

namespace {

// The files a classification's report.json lists as its probability maps, or nullopt when
// there is no report or it predates the manifest.
std::optional<std::vector<std::string>> manifest_files(const std::string& dir) {
  const fs::path report = fs::path(dir) / "report.json";
  std::error_code ec;
  if (!fs::is_regular_file(report, ec)) return std::nullopt;
  std::ifstream in(report);
  const nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  if (j.is_discarded()) throw Error(report.string() + ": not valid JSON");
  if (!j.contains("outputs")) return std::nullopt;
  const auto& list = j["outputs"].value("probabilities", nlohmann::json());
  if (!list.is_array() || list.empty())
    throw Error(report.string() + ": outputs.probabilities is not a list of files");
  std::vector<std::string> out;
  for (const auto& f : list) {
    const std::string name = f.is_string() ? f.get<std::string>() : "";
    if (name.empty() || name.find('/') != std::string::npos)
      throw Error(report.string() + ": outputs.probabilities holds " + f.dump() +
                  ", not a file name");
    const fs::path p = fs::path(dir) / name;
    if (!fs::is_regular_file(p, ec))
      throw Error(p.string() + ": listed in " + report.string() + " but missing");
    out.push_back(p.string());
  }
  return out;
}

// The part of "<prefix><name>.nii[.gz]" after the prefix, or "" when the name is not one.
std::string suffix_of(const std::string& file, const std::string& prefix) {
  if (file.rfind(prefix, 0) != 0) return "";
  for (const char* ext : {".nii.gz", ".nii"})
    if (io_detail::ends_with(file, ext) && file.size() > prefix.size() + std::strlen(ext))
      return file.substr(prefix.size(), file.size() - prefix.size() - std::strlen(ext));
  return "";
}

}  // namespace

std::string tissue_of(const std::string& path) {
  // A class with a role in its classification's report ("lesion", the outlier class) is
  // named by it.
  const fs::path report = fs::path(path).parent_path() / "report.json";
  std::error_code ec;
  if (fs::is_regular_file(report, ec)) {
    std::ifstream in(report);
    const nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
    if (!j.is_discarded() && j.is_object() && j.contains("outputs") && j.contains("class_names")) {
      const auto& files = j["outputs"].value("probabilities", nlohmann::json());
      const auto& names = j["class_names"];
      const std::string file = fs::path(path).filename().string();
      for (size_t k = 0;
           files.is_array() && names.is_array() && k < files.size() && k < names.size(); ++k)
        if (files[k].is_string() && files[k].get<std::string>() == file && names[k].is_string() &&
            names[k].get<std::string>() == "lesion")
          return "lesion";
    }
  }
  std::string n = fs::path(path).filename().string();
  n = n.substr(0, n.find(".nii"));
  const auto us = n.find('_');
  return us == std::string::npos ? n : n.substr(us + 1);
}

std::vector<std::string> probability_files(const std::string& dir) {
  std::error_code ec;
  if (!fs::is_directory(dir, ec)) throw Error(dir + ": not a folder of probability volumes");
  if (auto listed = manifest_files(dir)) return *listed;
  // Without a manifest: prob_<k> (or probability_<k>) in class order (prob_10 after prob_9),
  // else the phantom's fraction_<tissue> in label order; other names after them by name.
  for (const char* prefix : {"prob_", "probability_", "fraction_"}) {
    std::vector<std::pair<std::pair<long, std::string>, std::string>> found;
    for (const auto& e : fs::directory_iterator(dir, ec)) {
      const std::string name = suffix_of(e.path().filename().string(), prefix);
      if (name.empty()) continue;
      long rank = 1000000000L;
      if (std::all_of(name.begin(), name.end(), ::isdigit) && name.size() < 9)
        rank = std::stol(name);
      for (int t = 0; t < kPhantomTissues; ++t)
        if (name == phantom_tissue_name(t)) rank = 100000000L + t;
      found.push_back({{rank, name}, e.path().string()});
    }
    if (found.empty()) continue;
    std::sort(found.begin(), found.end());
    std::vector<std::string> out;
    for (const auto& f : found) out.push_back(f.second);
    return out;
  }
  throw Error(dir + ": no prob_<k>.nii[.gz] or fraction_<tissue>.nii[.gz] files");
}

}  // namespace voxfuse
