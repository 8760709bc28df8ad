#include "semnav/features/orb_descriptor.hpp"

#include "semnav/features/descriptor.hpp"

#include <cmath>
#include <opencv2/core/hal/intrin.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>
#include <string>

namespace semnav {
namespace {

constexpr int kHalfPatch = 15;
constexpr int kRange = 16;   // pattern coordinates lie in [-13, 12]; searched a little wider
constexpr int kSweep = 30;   // keypoints placed -kSweep..kSweep px from a probe's edge
constexpr int kProbeSize = 160;

// Half-width of the circular orientation patch per row, symmetric as in ORB-SLAM / OpenCV.
struct CirclePatch {
    int umax[kHalfPatch + 1];
    // Per row v: u weights (u for |u| <= umax[v], else 0) and v-weighted masks over the 32
    // pixels u = -15..16 a row load covers, as int16 lanes for the dot products.
    alignas(16) short u_weight[kHalfPatch + 1][32];
    alignas(16) short v_weight[kHalfPatch + 1][32];

    CirclePatch() {
        const int vmax = static_cast<int>(std::floor(kHalfPatch * std::sqrt(2.0) / 2 + 1));
        const int vmin = static_cast<int>(std::ceil(kHalfPatch * std::sqrt(2.0) / 2));
        for (int v = 0; v <= vmax; ++v)
            umax[v] = static_cast<int>(std::round(std::sqrt(double(kHalfPatch * kHalfPatch - v * v))));
        for (int v = kHalfPatch, v0 = 0; v >= vmin; --v) {
            while (umax[v0] == umax[v0 + 1]) ++v0;
            umax[v] = v0;
            ++v0;
        }
        for (int v = 0; v <= kHalfPatch; ++v)
            for (int i = 0; i < 32; ++i) {
                const int u = i - kHalfPatch;
                const bool inside = std::abs(u) <= umax[v];
                u_weight[v][i] = static_cast<short>(inside ? u : 0);
                v_weight[v][i] = static_cast<short>(inside ? v : 0);
            }
    }
};

const CirclePatch& circle_patch() {
    static const CirclePatch patch;
    return patch;
}

// OpenCV's ORB descriptors of keypoints at level 0 with one angle (the probe reads them).
cv::Mat opencv_descriptors(const cv::Mat& image, const std::vector<cv::Point>& pixels,
                           const std::vector<float>& angles) {
    cv::Ptr<cv::ORB> orb = cv::ORB::create(static_cast<int>(pixels.size()), 1.2f, 1, 19, 0, 2,
                                           cv::ORB::HARRIS_SCORE, 31, 20);
    std::vector<cv::KeyPoint> keypoints;
    for (size_t i = 0; i < pixels.size(); ++i)
        keypoints.emplace_back(cv::Point2f(pixels[i]), 31.0f, angles[i], 0.0f, 0);
    cv::Mat descriptors;
    orb->compute(image, keypoints, descriptors);
    if (keypoints.size() != pixels.size())
        throw std::runtime_error("OpenCV's ORB dropped probe keypoints");
    for (size_t i = 0; i < pixels.size(); ++i)
        if (cv::Point(keypoints[i].pt) != pixels[i]) throw std::runtime_error("OpenCV's ORB reordered probe keypoints");
    return descriptors;
}

bool bit(const cv::Mat& descriptors, int row, int index) {
    return (descriptors.at<uchar>(row, index / 8) >> (index % 8)) & 1;
}

// Reads which point pairs the 256 tests compare along one direction: a step edge (dark
// before it, bright from it, and the reverse) is swept past keypoints at angle 0. The blurred
// profile f is computed here as OpenCV computes it, so bit i of the keypoint k px from the
// edge is exactly f(k + p_i) < f(k + q_i), p and q the test points' coordinates along the
// direction. With OpenCV's own blur the true (p, q) predicts every observed bit; a few
// mispredictions are tolerated should another OpenCV build blur a pixel differently.
class EdgeProbe {
public:
    // direction: (1, 0) x, (0, 1) y, (1, 1) x + y.
    EdgeProbe(int dx, int dy) : vertical_(dx == 0) {
        const int c = kProbeSize / 2;
        for (int polarity = 0; polarity < 2; ++polarity) {
            cv::Mat image(kProbeSize, kProbeSize, CV_8U);
            for (int y = 0; y < kProbeSize; ++y)
                for (int x = 0; x < kProbeSize; ++x) {
                    const bool beyond = dx * (x - c) + dy * (y - c) >= 0;
                    image.at<uchar>(y, x) = (beyond == (polarity == 0)) ? 255 : 0;
                }
            // Keypoints step along x (along y for the y probe), so a test point lies
            // s = k + (its x, y or x + y) from the edge, and away from the image border the
            // blurred image is a function of s alone.
            const cv::Mat blurred = blur_as_opencv_orb(image);
            std::vector<cv::Point> pixels;
            for (int k = -kSweep; k <= kSweep; ++k)
                pixels.push_back(vertical_ ? cv::Point(c, c + k) : cv::Point(c + k, c));
            for (int s = -kProfile; s <= kProfile; ++s)
                profile_[polarity][s + kProfile] = vertical_ ? blurred.at<uchar>(c + s, c) : blurred.at<uchar>(c, c + s);
            bits_[polarity] = opencv_descriptors(image, pixels, std::vector<float>(pixels.size(), 0.0f));
        }
    }

    /// Observed bits the candidate (p, q) of `test` mispredicts, counted up to `limit` + 1.
    int mismatches(int test, int p, int q, int limit) const {
        int count = 0;
        for (int polarity = 0; polarity < 2; ++polarity)
            for (int k = -kSweep; k <= kSweep; ++k) {
                const bool predicted = profile_[polarity][k + p + kProfile] < profile_[polarity][k + q + kProfile];
                if (predicted != bit(bits_[polarity], k + kSweep, test) && ++count > limit) return count;
            }
        return count;
    }

private:
    static constexpr int kProfile = kSweep + 2 * kRange;
    bool vertical_;
    uchar profile_[2][2 * kProfile + 1];
    cv::Mat bits_[2];
};

OrbPattern read_opencv_pattern() {
    constexpr int kTolerance = 4;  // mispredicted bits of 3 x 122 observations per test
    const EdgeProbe along_x(1, 0), along_y(0, 1), diagonal(1, 1);
    OrbPattern pattern;
    struct Candidate {
        int p, q, misses;
    };
    for (int i = 0; i < 256; ++i) {
        // Along x alone a test with both points in one column predicts nothing (all such
        // pairs fit); the diagonal probe (x + y) settles those.
        std::vector<Candidate> xs, ys;
        for (int p = -kRange; p <= kRange; ++p)
            for (int q = -kRange; q <= kRange; ++q) {
                const int mx = along_x.mismatches(i, p, q, kTolerance), my = along_y.mismatches(i, p, q, kTolerance);
                if (mx <= kTolerance) xs.push_back({p, q, mx});
                if (my <= kTolerance) ys.push_back({p, q, my});
            }
        int best = kTolerance + 1, ties = 0;
        for (const Candidate& x : xs)
            for (const Candidate& y : ys) {
                if (x.misses + y.misses > kTolerance) continue;
                const int misses = x.misses + y.misses +
                                   diagonal.mismatches(i, x.p + y.p, x.q + y.q, kTolerance - x.misses - y.misses);
                if (misses > best) continue;
                ties = misses == best ? ties + 1 : 1;
                best = misses;
                pattern.x[2 * i] = static_cast<float>(x.p);
                pattern.y[2 * i] = static_cast<float>(y.p);
                pattern.x[2 * i + 1] = static_cast<float>(x.q);
                pattern.y[2 * i + 1] = static_cast<float>(y.q);
            }
        if (best > kTolerance || ties != 1)
            throw std::runtime_error("cannot read test " + std::to_string(i) + " of OpenCV's ORB (" +
                                     (best > kTolerance ? std::string("no point pair fits its bits")
                                                        : std::to_string(ties) + " point pairs fit equally") +
                                     ")");
    }
    return pattern;
}

// Our descriptors must be OpenCV's on a textured image at many angles, or the pattern (or the
// rotation's rounding) is not OpenCV's and the shipped vocabulary would not fit.
void check_against_opencv(const OrbPattern& pattern) {
    cv::Mat image(kProbeSize, kProbeSize, CV_8U);
    cv::RNG rng(7);
    rng.fill(image, cv::RNG::UNIFORM, 0, 256);
    cv::GaussianBlur(image, image, cv::Size(5, 5), 1.5);  // texture at the pattern's scale
    std::vector<cv::Point> pixels;
    std::vector<float> angles;
    for (int i = 0; i < 400; ++i) {
        pixels.emplace_back(30 + (i * 7) % 100, 30 + (i * 13) % 100);
        angles.push_back(static_cast<float>(i) * 0.9f);  // 0 .. 359.1 degrees
    }
    const cv::Mat expected = opencv_descriptors(image, pixels, angles);
    cv::Mat ours(static_cast<int>(pixels.size()), kDescriptorBytes, CV_8U);
    compute_orb_descriptors(blur_as_opencv_orb(image), pixels, angles, pattern, ours, 0);
    // Here they are equal bit for bit (tested); another OpenCV build's blur may flip a bit
    // where a test compares near-equal pixels.
    const double differing = cv::norm(expected, ours, cv::NORM_HAMMING);
    if (differing > 0.005 * expected.total() * 8)
        throw std::runtime_error("descriptors with the tests read from OpenCV's ORB differ from OpenCV's in " +
                                 std::to_string(static_cast<int>(differing)) + " of " +
                                 std::to_string(expected.total() * 8) + " bits");
}

}  // namespace

cv::Mat blur_as_opencv_orb(const cv::Mat& image) {
    // OpenCV's ORB blurs each level as a region of its bordered pyramid image; the pattern is
    // read and checked with that blur.
    constexpr int border = 8;
    cv::Mat padded, blurred;
    cv::copyMakeBorder(image, padded, border, border, border, border, cv::BORDER_REFLECT_101);
    cv::GaussianBlur(padded(cv::Rect(border, border, image.cols, image.rows)), blurred, cv::Size(7, 7), 2, 2,
                     cv::BORDER_REFLECT_101);
    return blurred;
}

const OrbPattern& OrbPattern::opencv() {
    // Why read, not copied: the pattern is OpenCV's data, and the shipped vocabulary was
    // trained on descriptors OpenCV computed, so these must be the very same tests.
    static const OrbPattern pattern = [] {
        try {
            OrbPattern p = read_opencv_pattern();
            check_against_opencv(p);
            return p;
        } catch (const std::exception& e) {
            throw std::runtime_error(std::string("the ORB descriptor uses OpenCV's ORB tests, read from the linked "
                                                 "OpenCV " CV_VERSION " at start, and that failed: ") + e.what());
        }
    }();
    return pattern;
}

float intensity_centroid_angle(const cv::Mat& image, int x, int y) {
    const CirclePatch& patch = circle_patch();
    const uchar* center = image.ptr<uchar>(y) + x;
    const int step = static_cast<int>(image.step1());
    // m10 = sum u (I(u, v) + I(u, -v)), m01 = sum v (I(u, v) - I(u, -v)) over the patch; each
    // row pair is 32 pixels (u = -15..16) as four int16 vectors, weights zero outside.
    cv::v_int32x4 m10 = cv::v_setzero_s32(), m01 = cv::v_setzero_s32();
    for (int v = 0; v <= kHalfPatch; ++v) {
        const uchar* plus_row = center + v * step - kHalfPatch;
        const uchar* minus_row = center - v * step - kHalfPatch;
        for (int half = 0; half < 2; ++half) {
            cv::v_uint16x8 plus_lo, plus_hi, minus_lo, minus_hi;
            cv::v_expand(cv::v_load(plus_row + 16 * half), plus_lo, plus_hi);
            cv::v_expand(cv::v_load(minus_row + 16 * half), minus_lo, minus_hi);
            const cv::v_int16x8 p[2] = {cv::v_reinterpret_as_s16(plus_lo), cv::v_reinterpret_as_s16(plus_hi)};
            const cv::v_int16x8 m[2] = {cv::v_reinterpret_as_s16(minus_lo), cv::v_reinterpret_as_s16(minus_hi)};
            for (int j = 0; j < 2; ++j) {
                const int lane = 16 * half + 8 * j;
                const cv::v_int16x8 uw = cv::v_load(&patch.u_weight[v][lane]);
                if (v == 0) {  // the centre row counts once
                    m10 += cv::v_dotprod(p[j], uw);
                    continue;
                }
                m10 += cv::v_dotprod(p[j] + m[j], uw);
                m01 += cv::v_dotprod(p[j] - m[j], cv::v_load(&patch.v_weight[v][lane]));
            }
        }
    }
    return cv::fastAtan2(static_cast<float>(cv::v_reduce_sum(m01)), static_cast<float>(cv::v_reduce_sum(m10)));
}

void compute_orb_descriptors(const cv::Mat& blurred, const std::vector<cv::Point>& pixels,
                             const std::vector<float>& angles_deg, const OrbPattern& pattern,
                             cv::Mat& out, int row) {
    const int step = static_cast<int>(blurred.step1());
    alignas(16) int offsets[512];
    const cv::v_int32x4 v_step = cv::v_setall_s32(step);
    for (size_t k = 0; k < pixels.size(); ++k) {
        // As OpenCV: radians in float, cos / sin rounded to float, then
        // x' = x cos - y sin, y' = x sin + y cos rounded half to even.
        const float angle = angles_deg[k] * static_cast<float>(CV_PI / 180.f);
        const float a = static_cast<float>(std::cos(static_cast<double>(angle)));
        const float b = static_cast<float>(std::sin(static_cast<double>(angle)));
        const cv::v_float32x4 va = cv::v_setall_f32(a), vb = cv::v_setall_f32(b);
        for (int j = 0; j < 512; j += 4) {
            const cv::v_float32x4 px = cv::v_load(&pattern.x[j]), py = cv::v_load(&pattern.y[j]);
            const cv::v_int32x4 ix = cv::v_round(px * va - py * vb);
            const cv::v_int32x4 iy = cv::v_round(px * vb + py * va);
            cv::v_store(&offsets[j], iy * v_step + ix);
        }
        const uchar* center = blurred.ptr<uchar>(pixels[k].y) + pixels[k].x;
        uchar* desc = out.ptr<uchar>(row + static_cast<int>(k));
        for (int i = 0; i < 32; ++i) {
            const int* o = offsets + 16 * i;
            int value = 0;
            for (int b_ = 0; b_ < 8; ++b_) value |= (center[o[2 * b_]] < center[o[2 * b_ + 1]]) << b_;
            desc[i] = static_cast<uchar>(value);
        }
    }
}

}  // namespace semnav
