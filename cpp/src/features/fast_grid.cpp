#include "semnav/features/fast_grid.hpp"

#include <algorithm>
#include <cmath>
#include <opencv2/core/hal/intrin.hpp>

namespace semnav {
namespace {
constexpr int kEdge = 19;      // OpenCV ORB's edge threshold: the descriptor's room
constexpr int kFastRadius = 3;
constexpr int kCellSize = 30;  // grid cell (pixels at the level)
// The 16 pixels of the Bresenham circle of radius 3, clockwise from the top (FAST's order).
constexpr int kCircle[16][2] = {{0, -3}, {1, -3}, {2, -2}, {3, -1}, {3, 0},  {3, 1},  {2, 2},  {1, 3},
                                {0, 3},  {-1, 3}, {-2, 2}, {-3, 1}, {-3, 0}, {-3, -1}, {-2, -2}, {-1, -3}};

// FAST-9 score of 16 pixels at once: the largest m such that 9 contiguous circle pixels are
// all >= m brighter (or all >= m darker) than the centre. Saturating differences make a pixel
// of the other sign count 0, so an arc with one dissents scores 0, as it should.
inline cv::v_uint8x16 arc_score(const cv::v_uint8x16 (&d)[16]) {
    cv::v_uint8x16 m2[16], m4[16], best = cv::v_setzero_u8();
    for (int k = 0; k < 16; ++k) m2[k] = cv::v_min(d[k], d[(k + 1) & 15]);
    for (int k = 0; k < 16; ++k) m4[k] = cv::v_min(m2[k], m2[(k + 2) & 15]);
    for (int k = 0; k < 16; ++k)
        best = cv::v_max(best, cv::v_min(cv::v_min(m4[k], m4[(k + 4) & 15]), d[(k + 8) & 15]));
    return best;
}

int arc_score_scalar(const uchar* p, const int (&offsets)[16]) {
    int best = 0;
    for (int sign = 0; sign < 2; ++sign)
        for (int k = 0; k < 16; ++k) {
            int m = 255;
            for (int j = 0; j < 9; ++j) {
                const int diff = sign ? p[0] - p[offsets[(k + j) & 15]] : p[offsets[(k + j) & 15]] - p[0];
                m = std::min(m, std::max(diff, 0));
            }
            best = std::max(best, m);
        }
    return best;
}

}  // namespace

void FastGridDetector::fast9(const cv::Mat& image, int threshold, std::vector<cv::KeyPoint>& out) {
    // As cv::FAST (TYPE_9_16, non-maximum suppression): a pixel 3 px or more inside the image
    // is a corner when 9 contiguous circle pixels are all brighter than centre + t or all
    // darker than centre - t; its response is its score - 1 (the largest t it passes), and it
    // is kept when its response beats those of all 8 neighbours (non-corners count 0).
    // cv::FAST tests candidates and scores only those; at the fallback threshold (7) most
    // pixels are candidates, so scoring every pixel 16 at a time is faster.
    const int rows = image.rows, cols = image.cols;
    threshold = std::clamp(threshold, 0, 255);  // as cv::FAST; no score exceeds 255
    if (rows < 7 || cols < 7 || threshold == 255) return;
    const int step = static_cast<int>(image.step1());
    int offsets[16];
    for (int k = 0; k < 16; ++k) offsets[k] = kCircle[k][0] + kCircle[k][1] * step;
    // Three rows of responses (0: not a corner), one pixel of zeros on each side.
    response_rows_.assign(3 * (cols + 2), 0);
    auto row_of = [&](int y) { return response_rows_.data() + (y % 3) * (cols + 2) + 1; };
    const cv::v_uint8x16 v_t = cv::v_setall_u8(static_cast<uchar>(threshold));
    const cv::v_uint8x16 one = cv::v_setall_u8(1);

    for (int y = 3; y <= rows - 3; ++y) {
        if (y < rows - 3) {  // responses of row y
            uchar* r = row_of(y);
            std::fill(r - 1, r + cols + 1, 0);
            const uchar* center = image.ptr<uchar>(y);
            int x = 3;
            if (cols - 6 >= 16) {
                for (;; x += 16) {
                    if (x > cols - 3 - 16) x = cols - 3 - 16;  // last block overlaps the previous
                    const cv::v_uint8x16 c = cv::v_load(center + x);
                    // Any 9 contiguous circle pixels include two neighbouring compass points
                    // (0, 4, 8, 12): a block where no lane has such a pair beyond t in one
                    // direction has no corner of that direction (most of a flat wall).
                    cv::v_uint8x16 bright_pass[4], dark_pass[4];
                    for (int q = 0; q < 4; ++q) {
                        const cv::v_uint8x16 p = cv::v_load(center + x + offsets[4 * q]);
                        bright_pass[q] = (p - c) > v_t;
                        dark_pass[q] = (c - p) > v_t;
                    }
                    auto pairs = [](const cv::v_uint8x16 (&pass)[4]) {
                        return (pass[0] & pass[1]) | (pass[1] & pass[2]) | (pass[2] & pass[3]) | (pass[3] & pass[0]);
                    };
                    const bool maybe_bright = cv::v_check_any(pairs(bright_pass));
                    const bool maybe_dark = cv::v_check_any(pairs(dark_pass));
                    cv::v_uint8x16 score = cv::v_setzero_u8();
                    if (maybe_bright || maybe_dark) {
                        cv::v_uint8x16 brighter[16], darker[16];
                        for (int k = 0; k < 16; ++k) {
                            const cv::v_uint8x16 p = cv::v_load(center + x + offsets[k]);
                            brighter[k] = p - c;  // saturating: 0 where darker
                            darker[k] = c - p;
                        }
                        if (maybe_bright) score = arc_score(brighter);
                        if (maybe_dark) score = cv::v_max(score, arc_score(darker));
                    }
                    // corner: score > t; response score - 1 (>= t >= 1), else 0
                    const cv::v_uint8x16 corner = score > v_t;
                    cv::v_store(r + x, (score - one) & corner);
                    if (x == cols - 3 - 16) break;
                }
            } else {
                for (; x < cols - 3; ++x) {
                    const int score = arc_score_scalar(center + x, offsets);
                    r[x] = static_cast<uchar>(score > threshold ? score - 1 : 0);
                }
            }
        }
        // Non-maximum suppression of row y - 1, now that rows y - 2 .. y are known.
        const int ny = y - 1;
        if (ny < 3) continue;
        const uchar* above = row_of(ny - 1);
        const uchar* mid = row_of(ny);
        const uchar* below = ny + 1 < rows - 3 ? row_of(ny + 1) : nullptr;
        auto emit = [&](int x) {
            out.emplace_back(static_cast<float>(x), static_cast<float>(ny), 7.0f, -1.0f, static_cast<float>(mid[x]));
        };
        int x = 3;
        for (; x + 16 <= cols - 3; x += 16) {
            const cv::v_uint8x16 v = cv::v_load(mid + x);
            cv::v_uint8x16 around = cv::v_max(cv::v_load(mid + x - 1), cv::v_load(mid + x + 1));
            around = cv::v_max(around, cv::v_max(cv::v_load(above + x - 1), cv::v_load(above + x)));
            around = cv::v_max(around, cv::v_load(above + x + 1));
            if (below != nullptr) {
                around = cv::v_max(around, cv::v_max(cv::v_load(below + x - 1), cv::v_load(below + x)));
                around = cv::v_max(around, cv::v_load(below + x + 1));
            }
            // Strictly above every neighbour (a non-corner, 0, never is).
            for (int mask = cv::v_signmask(v > around); mask != 0; mask &= mask - 1) emit(x + __builtin_ctz(mask));
        }
        for (; x < cols - 3; ++x) {
            const int v = mid[x];
            if (v == 0) continue;
            if (v > mid[x - 1] && v > mid[x + 1] && v > above[x - 1] && v > above[x] && v > above[x + 1] &&
                (below == nullptr || (v > below[x - 1] && v > below[x] && v > below[x + 1])))
                emit(x);
        }
    }
}

cv::Rect FastGridDetector::area(const cv::Size& level) {
    const int margin = kEdge - kFastRadius;
    return cv::Rect(margin, margin, std::max(0, level.width - 2 * margin), std::max(0, level.height - 2 * margin));
}

void FastGridDetector::detect(const cv::Mat& level, int threshold, int fallback_threshold,
                              std::vector<cv::KeyPoint>& out) {
    out.clear();
    const cv::Rect roi = area(level.size());
    if (roi.width < kCellSize / 2 || roi.height < kCellSize / 2) return;
    const int cols = std::max(1, roi.width / kCellSize), rows = std::max(1, roi.height / kCellSize);
    const int cell_w = static_cast<int>(std::ceil(double(roi.width) / cols));
    const int cell_h = static_cast<int>(std::ceil(double(roi.height) / rows));

    // FAST reads 3 px around a corner, so inside the ROI corners lie >= 3 px from its sides:
    // in level pixels [19, size - 19), as the per-cell detector's cells, which overlap by 6 px.
    corners_.clear();
    fast9(level(roi), fallback_threshold, corners_);

    const int cells = cols * rows;
    cell_of_.resize(corners_.size());
    strong_.assign(cells, 0);
    start_.assign(cells + 1, 0);
    for (size_t i = 0; i < corners_.size(); ++i) {
        const cv::Point2f& p = corners_[i].pt;
        const int c = std::min(cols - 1, (static_cast<int>(p.x) - kFastRadius) / cell_w);
        const int r = std::min(rows - 1, (static_cast<int>(p.y) - kFastRadius) / cell_h);
        cell_of_[i] = r * cols + c;
        if (corners_[i].response >= threshold) ++strong_[cell_of_[i]];
    }
    // A cell keeps its strong corners, or all when it has none; a counting sort by cell keeps
    // FAST's row-major order inside each cell.
    auto kept = [&](size_t i) { return strong_[cell_of_[i]] == 0 || corners_[i].response >= threshold; };
    for (size_t i = 0; i < corners_.size(); ++i)
        if (kept(i)) ++start_[cell_of_[i] + 1];
    for (int cell = 0; cell < cells; ++cell) start_[cell + 1] += start_[cell];
    out.resize(start_[cells]);
    for (size_t i = 0; i < corners_.size(); ++i) {
        if (!kept(i)) continue;
        cv::KeyPoint& kp = out[start_[cell_of_[i]]++];
        kp = corners_[i];
        kp.pt.x += roi.x;
        kp.pt.y += roi.y;
    }
}

}  // namespace semnav
