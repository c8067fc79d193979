#pragma once
// The README's quoted output and prose numbers, checked against what the commands print today
// and, in update mode, rewritten to it.
//
// A check passes when the README says exactly what the code printed or computed. With the
// environment variable SINDY_UPDATE_README=1 (scripts/results sets it, then runs the checks again
// without it) a stale text is replaced in README.md instead: a quoted output line by the printed
// line of the same shape, a prose text by the expected one, where "the same shape" means equal
// up to the numbers in it (every number free; whitespace, line breaks included, matched as
// whitespace). Only numbers change: a line or sentence whose words changed still fails, and so
// does one whose shape matches twice (which one to rewrite is then unclear). README.md is written
// atomically (sysid::WriteFileAtomically).

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <boost/test/unit_test.hpp>

#include "sysid/csv.hpp"
#include "test_util.hpp"

namespace test_util {

inline bool UpdatingReadme() {
  const char* value = std::getenv("SINDY_UPDATE_README");
  return value != nullptr && std::string(value) == "1";
}

inline std::filesystem::path ReadmePath() {
  return std::filesystem::path(SINDY_SOURCE_DIR) / "README.md";
}

inline std::string ReadWholeReadme() { return ReadText(ReadmePath()); }

// Temporary file and rename (sysid::WriteFileAtomically): an interrupted update leaves the old
// README.
inline void WriteWholeReadme(const std::string& text) {
  sysid::WriteFileAtomically(ReadmePath(), text);
}

// A number as the README and the tool print them: an optional sign (ASCII or U+2212), digits
// with optional thousands groups, a fraction and an exponent.
inline const std::string& NumberPattern() {
  static const std::string pattern =
      "(?:-|\\+|\xE2\x88\x92)?[0-9]+(?:,[0-9]{3})*(?:\\.[0-9]+)?(?:[eE][-+]?[0-9]+)?";
  return pattern;
}

// The pieces of `text`: numbers (odd positions) between the text around them (even positions).
inline std::vector<std::string> SplitNumbers(const std::string& text) {
  static const std::regex number(NumberPattern());
  std::vector<std::string> pieces;
  std::size_t at = 0;
  for (auto it = std::sregex_iterator(text.begin(), text.end(), number);
       it != std::sregex_iterator(); ++it) {
    pieces.push_back(text.substr(at, static_cast<std::size_t>(it->position()) - at));
    pieces.push_back(it->str());
    at = static_cast<std::size_t>(it->position() + it->length());
  }
  pieces.push_back(text.substr(at));
  return pieces;
}

// The regex of texts shaped like `text`: its words and signs literally (runs of whitespace as
// whitespace), each number a capture group of any number.
inline std::string ShapePattern(const std::string& text) {
  const std::vector<std::string> pieces = SplitNumbers(text);
  std::string pattern;
  for (std::size_t i = 0; i < pieces.size(); ++i) {
    if (i % 2 == 1) {
      pattern += "(" + NumberPattern() + ")";
      continue;
    }
    bool space = false;
    for (const char c : pieces[i]) {
      if (c == ' ' || c == '\n' || c == '\t') {
        if (!space) pattern += "\\s+";
        space = true;
        continue;
      }
      space = false;
      if (std::string("\\^$.|?*+()[]{}").find(c) != std::string::npos) pattern += '\\';
      pattern += c;
    }
  }
  return pattern;
}

// [begin, end) of the section under the heading that starts with `heading` (to the next "## ").
inline std::pair<std::size_t, std::size_t> SectionRange(const std::string& readme,
                                                        const std::string& heading) {
  std::size_t begin = readme.rfind(heading, 0) == 0 ? 0 : readme.find("\n" + heading);
  if (begin == std::string::npos) return {std::string::npos, std::string::npos};
  if (readme[begin] == '\n') ++begin;
  std::size_t end = readme.find("\n## ", begin + heading.size());
  return {begin, end == std::string::npos ? readme.size() : end + 1};
}

/// The README's section under `heading` (from the heading line to the next "## "), or "" when
/// there is none.
inline std::string ReadmeSection(const std::string& heading) {
  const std::string readme = ReadWholeReadme();
  const auto [begin, end] = SectionRange(readme, heading);
  return begin == std::string::npos ? std::string() : readme.substr(begin, end - begin);
}

/// The non-empty lines of the ```text blocks in the README section under `heading`: the output a
/// walk-through quotes.
inline std::vector<std::string> ReadmeTextLines(const std::string& heading) {
  std::istringstream section(ReadmeSection(heading));
  std::vector<std::string> quoted;
  bool block = false;
  for (std::string line; std::getline(section, line);) {
    if (line == "```text") {
      block = true;
    } else if (line.rfind("```", 0) == 0) {
      block = false;
    } else if (block && !line.empty()) {
      quoted.push_back(line);
    }
  }
  return quoted;
}

// The parts of a quoted line between its elisions ("..."), in order; a line without one is
// one part.
inline std::vector<std::string> QuotedParts(const std::string& q) {
  std::vector<std::string> parts;
  std::size_t at = 0;
  for (std::size_t dots = q.find("..."); dots != std::string::npos; dots = q.find("...", at)) {
    parts.push_back(q.substr(at, dots - at));
    at = dots + 3;
  }
  parts.push_back(q.substr(at));
  return parts;
}

// Whether `line` holds every part of `parts` in order (an elided quote matches the line it
// shortens).
inline bool HoldsInOrder(const std::string& line, const std::vector<std::string>& parts) {
  std::size_t at = 0;
  for (const std::string& part : parts) {
    const std::size_t found = line.find(part, at);
    if (found == std::string::npos) return false;
    at = found + part.size();
  }
  return true;
}

// The text of `line` that an elided quote of shape `parts` stands for, with the line's numbers:
// each part's match by shape, in order, joined by "..."; empty when the line does not match.
inline std::string MatchByShape(const std::string& line, const std::vector<std::string>& parts) {
  std::string out;
  auto from = line.cbegin();
  for (std::size_t k = 0; k < parts.size(); ++k) {
    std::smatch m;
    if (parts[k].empty()) {
      if (k > 0) out += "...";
      continue;
    }
    if (!std::regex_search(from, line.cend(), m, std::regex(ShapePattern(parts[k])))) return "";
    out += (k > 0 ? "..." : "") + m.str();
    from = m[0].second;
  }
  return out;
}

/// Every line of the ```text blocks under `heading` (ReadmeTextLines) was printed (`printed`, the
/// commands' output), except a line "..." and those `skip` accepts. A quoted line with "..." in it
/// stands for a printed line holding its parts in that order. `normalize` is applied to both sides
/// before they are compared (e.g. to drop a wall time, or to write a temporary path as the README
/// does). In update mode a quoted line that was not printed is replaced by the printed line
/// of its shape (elisions kept), taken in order: the first such line after the one that matched
/// the quoted line before it.
template <typename Skip, typename Normalize>
void CheckQuotedLines(const std::string& heading, const std::vector<std::string>& quoted,
                      const std::string& printed, Skip skip, Normalize normalize) {
  std::vector<std::string> raw, lines;
  {
    std::istringstream in(printed);
    for (std::string line; std::getline(in, line);) {
      raw.push_back(line);
      lines.push_back(normalize(line));
    }
  }
  std::size_t next = 0;  // the printed line after the last quoted one found
  std::string readme = UpdatingReadme() ? ReadWholeReadme() : std::string();
  bool changed = false;
  for (const std::string& q : quoted) {
    if (q == "..." || skip(q)) continue;
    const std::string wanted = normalize(q);
    const std::vector<std::string> parts = QuotedParts(wanted);
    bool found = false;
    for (std::size_t i = 0; i < lines.size() && !found; ++i) {
      const std::size_t at = (next + i) % lines.size();  // in order first, then anywhere
      if (HoldsInOrder(lines[at], parts)) {
        if (at >= next) next = at + 1;
        found = true;
      }
    }
    if (found) continue;
    if (UpdatingReadme()) {
      // The printed line as normalized, unless normalizing changes the quote itself (a wall
      // time both sides drop): then as printed, so that the README keeps what it quotes.
      const bool as_printed = wanted != q;
      const std::vector<std::string> quote_parts = QuotedParts(q);
      std::string replacement;
      for (std::size_t i = next; i < lines.size() && replacement.empty(); ++i) {
        replacement = as_printed ? MatchByShape(raw[i], quote_parts) : MatchByShape(lines[i], parts);
        if (!replacement.empty()) next = i + 1;
      }
      const auto [begin, end] = SectionRange(readme, heading);
      const std::size_t at =
          begin == std::string::npos ? std::string::npos : readme.find("\n" + q + "\n", begin);
      if (!replacement.empty() && at != std::string::npos && at < end) {
        readme.replace(at + 1, q.size(), replacement);
        changed = true;
        BOOST_TEST_MESSAGE("README updated: '" << q << "' -> '" << replacement << "'");
        continue;
      }
    }
    BOOST_TEST(false, "README line not printed: " << q);
  }
  if (changed) WriteWholeReadme(readme);
}

inline void CheckQuotedLines(const std::string& heading, const std::vector<std::string>& quoted,
                             const std::string& printed) {
  CheckQuotedLines(
      heading, quoted, printed, [](const std::string&) { return false; },
      [](const std::string& line) { return line; });
}

/// In update mode, replaces the whole line `old_line` of the section under `heading` by
/// `new_line` (e.g. a table row rebuilt from the computed cells); returns whether it did.
inline bool UpdateReadmeLine(const std::string& heading, const std::string& old_line,
                             const std::string& new_line) {
  if (!UpdatingReadme()) return false;
  std::string readme = ReadWholeReadme();
  const auto [begin, end] = SectionRange(readme, heading);
  if (begin == std::string::npos) return false;
  const std::size_t at = readme.find("\n" + old_line + "\n", begin);
  if (at == std::string::npos || at >= end) return false;
  readme.replace(at + 1, old_line.size(), new_line);
  WriteWholeReadme(readme);
  BOOST_TEST_MESSAGE("README updated: '" << old_line << "' -> '" << new_line << "'");
  return true;
}

/// The section under `heading` says `expected` (runs of whitespace, line breaks included, read as
/// one space). In update mode a
/// section that does not, but has exactly one text of its shape, gets that text's numbers
/// replaced by `expected`'s (the words and line breaks stay as they are).
inline void CheckReadmeText(const std::string& heading, const std::string& expected) {
  std::string readme = ReadWholeReadme();
  const auto [begin, end] = SectionRange(readme, heading);
  BOOST_TEST_REQUIRE(begin != std::string::npos, "the README has no section " << heading);
  std::string section = readme.substr(begin, end - begin);
  // Runs of whitespace (line breaks and a list item's indentation) read as one space.
  const auto collapse = [](const std::string& text) {
    std::string out;
    for (const char c : text) {
      const bool space = c == ' ' || c == '\n' || c == '\t';
      if (space && !out.empty() && out.back() == ' ') continue;
      out.push_back(space ? ' ' : c);
    }
    return out;
  };
  if (collapse(section).find(collapse(expected)) != std::string::npos) return;
  if (UpdatingReadme()) {
    const std::regex shape(ShapePattern(expected));
    const auto first = std::sregex_iterator(section.begin(), section.end(), shape);
    const long count = std::distance(first, std::sregex_iterator());
    if (count == 1) {
      const std::smatch& m = *first;
      const std::string old_text = m.str();
      std::vector<std::pair<std::size_t, std::size_t>> numbers;  // position and length of each
      for (std::size_t g = 1; g < m.size(); ++g) {
        numbers.emplace_back(static_cast<std::size_t>(m.position(g)),
                             static_cast<std::size_t>(m.length(g)));
      }
      const std::vector<std::string> pieces = SplitNumbers(expected);
      // The numbers from the last to the first, so that earlier positions stay valid.
      for (std::size_t g = numbers.size(); g-- > 0;) {
        section.replace(numbers[g].first, numbers[g].second, pieces[2 * g + 1]);
      }
      BOOST_TEST_MESSAGE("README updated: '" << old_text << "' -> '" << expected << "'");
      readme.replace(begin, end - begin, section);
      WriteWholeReadme(readme);
      return;
    }
    BOOST_TEST_MESSAGE("README: " << count << " texts shaped like '" << expected
                                  << "'; expected one to update");
  }
  BOOST_TEST(false, "the README's section " << heading << " does not say: " << expected);
}

}  // namespace test_util
