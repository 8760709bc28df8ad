#include <gtest/gtest.h>
#include <sys/stat.h>

#include <cstdio>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "semnav/core/error.hpp"
#include "semnav/io/image_io.hpp"

using namespace semnav;

namespace {

std::string temp_path(const std::string& name) { return ::testing::TempDir() + "semnav_image_io_" + name; }

std::vector<uint8_t> encode(const cv::Mat& image, const std::string& ext) {
    std::vector<uint8_t> bytes;
    cv::imencode(ext, image, bytes);
    return bytes;
}

std::string write(const std::string& name, const std::vector<uint8_t>& bytes) {
    const std::string path = temp_path(name);
    std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()), bytes.size());
    return path;
}

cv::Mat textured() {
    cv::Mat image(120, 160, CV_8UC3);
    cv::randu(image, 0, 255);
    return image;
}

std::string message_of(const std::string& path, bool depth = false) {
    try {
        if (depth) read_depth_raw(path);
        else read_rgb(path);
    } catch (const InputError& e) {
        return e.what();
    }
    return "";
}

}  // namespace

TEST(ImageIo, ReadsJpegAndPngAsRgb) {
    const cv::Mat bgr = textured();
    const cv::Mat from_png = read_rgb(write("ok.png", encode(bgr, ".png")));
    cv::Mat rgb;
    cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
    EXPECT_EQ(cv::norm(from_png, rgb, cv::NORM_INF), 0);
    const cv::Mat from_jpeg = read_rgb(write("ok.jpg", encode(bgr, ".jpg")));
    // The same libjpeg decodes both ways: our reader and OpenCV's agree to the bit.
    cv::Mat opencv_rgb;
    cv::cvtColor(cv::imread(temp_path("ok.jpg")), opencv_rgb, cv::COLOR_BGR2RGB);
    EXPECT_EQ(cv::norm(from_jpeg, opencv_rgb, cv::NORM_INF), 0);
}

TEST(ImageIo, TruncatedOrCorruptImagesAreErrorsNamingTheFile) {
    std::vector<uint8_t> jpeg = encode(textured(), ".jpg");
    jpeg.resize(jpeg.size() / 2);
    const std::string half_jpeg = write("half.jpg", jpeg);
    EXPECT_NE(message_of(half_jpeg).find(half_jpeg + ": corrupt or truncated JPEG"), std::string::npos);

    std::vector<uint8_t> png = encode(textured(), ".png");
    std::vector<uint8_t> half = png;
    half.resize(png.size() / 2);
    EXPECT_NE(message_of(write("half.png", half)).find("truncated"), std::string::npos);
    std::vector<uint8_t> flipped = png;
    flipped[png.size() / 2] ^= 0x40;
    EXPECT_NE(message_of(write("flip.png", flipped)).find("CRC mismatch in chunk IDAT"), std::string::npos);
}

TEST(ImageIo, SpecialEmptyAndMissingFilesAreRefusedWithoutReading) {
    const std::string fifo = temp_path("fifo.png");
    std::remove(fifo.c_str());
    ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
    EXPECT_NE(message_of(fifo).find("not a regular file"), std::string::npos);  // and no hang
    std::remove(fifo.c_str());
    EXPECT_NE(message_of(write("empty.png", {})).find("empty file"), std::string::npos);
    EXPECT_NE(message_of(temp_path("missing.png")).find("not found"), std::string::npos);
}

TEST(ImageIo, DepthMustBeOneChannelSixteenBitOrFloat) {
    cv::Mat depth(48, 64, CV_16UC1, cv::Scalar(1234));
    EXPECT_EQ(read_depth_raw(write("d.png", encode(depth, ".png"))).at<uint16_t>(5, 5), 1234);
    EXPECT_NE(message_of(write("d.jpg", encode(textured(), ".jpg")), true).find("JPEG"), std::string::npos);
    cv::Mat eight(48, 64, CV_8UC1, cv::Scalar(3));
    EXPECT_NE(message_of(write("d8.png", encode(eight, ".png")), true).find("8-bit"), std::string::npos);
}

TEST(ImageIo, HugeImagesAreRefusedFromTheirHeaderBeforeDecoding) {
    // 9000x8000 of one colour compresses to a small file but would take 216 MB decoded.
    const cv::Mat big(8000, 9000, CV_8UC3, cv::Scalar(10, 20, 30));
    EXPECT_NE(message_of(write("big.png", encode(big, ".png"))).find("refused before decoding"), std::string::npos);
    EXPECT_NE(message_of(write("big.jpg", encode(big, ".jpg"))).find("refused before decoding"), std::string::npos);
}
