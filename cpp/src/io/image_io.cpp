#include "semnav/io/image_io.hpp"

// jpeglib.h needs FILE and size_t declared first.
#include <csetjmp>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sys/stat.h>
#include <zlib.h>

#include <jpeglib.h>

#include "semnav/core/error.hpp"

namespace semnav {
namespace {

[[noreturn]] void fail(const std::string& path, const std::string& what) { throw InputError(path + ": " + what); }

}  // namespace

std::vector<uint8_t> read_image_file(const std::string& path) {
    struct stat info {};
    if (::stat(path.c_str(), &info) != 0) fail(path, "file not found or unreadable");
    // A FIFO or device would block or never end; only regular files are images.
    if (!S_ISREG(info.st_mode)) fail(path, "not a regular file");
    if (info.st_size == 0) fail(path, "empty file");
    if (static_cast<uint64_t>(info.st_size) > kMaxImageFileBytes)
        fail(path, "file is " + std::to_string(info.st_size >> 20) + " MiB, larger than any image semnav reads");
    std::ifstream in(path, std::ios::binary);
    if (!in) fail(path, "file not found or unreadable");
    std::vector<uint8_t> bytes(static_cast<size_t>(info.st_size));
    in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(bytes.size()));
    if (static_cast<size_t>(in.gcount()) != bytes.size()) fail(path, "could not read the whole file");
    return bytes;
}

namespace {

bool is_jpeg(const std::vector<uint8_t>& b) { return b.size() >= 3 && b[0] == 0xFF && b[1] == 0xD8 && b[2] == 0xFF; }

bool is_png(const std::vector<uint8_t>& b) {
    static const uint8_t kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
    return b.size() >= 8 && std::memcmp(b.data(), kSignature, 8) == 0;
}

uint32_t be32(const uint8_t* p) { return (uint32_t(p[0]) << 24) | (uint32_t(p[1]) << 16) | (uint32_t(p[2]) << 8) | p[3]; }

void check_pixels(const std::string& path, uint64_t width, uint64_t height) {
    if (width == 0 || height == 0) fail(path, "image has no pixels");
    if (width * height > kMaxImagePixels)
        fail(path, "image is " + std::to_string(width) + "x" + std::to_string(height) +
                       ", more pixels than any camera semnav reads (refused before decoding)");
}

// Walks the chunk list: every length in bounds, every CRC right, IHDR first and IEND last.
// libpng would report the same damage on stderr and OpenCV would only say "empty"; checking
// first names the problem and keeps the decoder quiet.
void check_png_structure(const std::string& path, const std::vector<uint8_t>& b) {
    size_t pos = 8;
    bool first = true;
    while (true) {
        if (pos + 12 > b.size()) fail(path, "truncated PNG (no IEND chunk)");
        const uint32_t length = be32(&b[pos]);
        if (length > b.size() - pos - 12) fail(path, "truncated or corrupt PNG (a chunk runs past the end of the file)");
        const uint8_t* type = &b[pos + 4];
        const uint32_t crc = static_cast<uint32_t>(::crc32(0L, type, length + 4));
        if (crc != be32(&b[pos + 8 + length]))
            fail(path, "corrupt PNG (CRC mismatch in chunk " + std::string(reinterpret_cast<const char*>(type), 4) + ")");
        if (first && std::memcmp(type, "IHDR", 4) != 0) fail(path, "corrupt PNG (first chunk is not IHDR)");
        if (first) {
            if (length < 8) fail(path, "corrupt PNG (short IHDR)");
            check_pixels(path, be32(&b[pos + 8]), be32(&b[pos + 12]));
        }
        first = false;
        if (std::memcmp(type, "IEND", 4) == 0) return;
        pos += 12 + length;
    }
}

// libjpeg error manager: errors jump back, warnings (corrupt data, premature end) are counted,
// and nothing is printed.
struct JpegErrors {
    jpeg_error_mgr manager;
    std::jmp_buf jump;
    int warnings = 0;
    char message[JMSG_LENGTH_MAX] = {0};
};

void jpeg_on_error(j_common_ptr info) {
    auto* errors = reinterpret_cast<JpegErrors*>(info->err);
    errors->manager.format_message(info, errors->message);
    std::longjmp(errors->jump, 1);
}

void jpeg_on_message(j_common_ptr info, int level) {
    auto* errors = reinterpret_cast<JpegErrors*>(info->err);
    if (level < 0 && errors->warnings++ == 0) errors->manager.format_message(info, errors->message);
}

void jpeg_quiet(j_common_ptr) {}

struct JpegDecode {
    jpeg_decompress_struct info{};
    JpegErrors errors;
    cv::Mat* rgb = nullptr;
    int components = 0;
    uint64_t width = 0, height = 0;
};

// Runs libjpeg between setjmp and longjmp; this frame holds no object with a destructor and
// writes its results only through `d`, so the jump back is well defined.
bool run_libjpeg(JpegDecode* d, const uint8_t* data, size_t size) {
    d->info.err = jpeg_std_error(&d->errors.manager);
    d->errors.manager.error_exit = jpeg_on_error;
    d->errors.manager.emit_message = jpeg_on_message;
    d->errors.manager.output_message = jpeg_quiet;
    if (setjmp(d->errors.jump)) {
        jpeg_destroy_decompress(&d->info);
        return false;
    }
    jpeg_create_decompress(&d->info);
    jpeg_mem_src(&d->info, data, static_cast<unsigned long>(size));
    jpeg_read_header(&d->info, TRUE);
    d->width = d->info.image_width, d->height = d->info.image_height;
    if (d->width * d->height > kMaxImagePixels) {  // refused by the caller, not decoded
        jpeg_destroy_decompress(&d->info);
        return true;
    }
    d->info.out_color_space = JCS_RGB;
    jpeg_start_decompress(&d->info);
    d->components = d->info.output_components;
    if (d->components == 3) {
        d->rgb->create(static_cast<int>(d->info.output_height), static_cast<int>(d->info.output_width), CV_8UC3);
        while (d->info.output_scanline < d->info.output_height) {
            JSAMPROW row = d->rgb->ptr<uint8_t>(static_cast<int>(d->info.output_scanline));
            jpeg_read_scanlines(&d->info, &row, 1);
        }
        jpeg_finish_decompress(&d->info);
    }
    jpeg_destroy_decompress(&d->info);
    return true;
}

// Decodes to RGB; any libjpeg warning makes the image corrupt (a truncated JPEG would
// otherwise decode with a grey lower part and be tracked as if real).
cv::Mat decode_jpeg_rgb(const std::string& path, const std::vector<uint8_t>& bytes) {
    cv::Mat rgb;
    auto d = std::make_unique<JpegDecode>();
    d->rgb = &rgb;
    if (!run_libjpeg(d.get(), bytes.data(), bytes.size()))
        fail(path, std::string("corrupt JPEG (") + d->errors.message + ")");
    check_pixels(path, d->width, d->height);
    if (d->components != 3)
        fail(path, "colour image has " + std::to_string(d->components) + " channel(s), expected 3");
    if (d->errors.warnings > 0) fail(path, std::string("corrupt or truncated JPEG (") + d->errors.message + ")");
    return rgb;
}

cv::Mat decode(const std::string& path, const std::vector<uint8_t>& bytes, int flags) {
    if (is_png(bytes)) check_png_structure(path, bytes);
    cv::Mat image;
    try {
        image = cv::imdecode(cv::Mat(1, static_cast<int>(bytes.size()), CV_8U, const_cast<uint8_t*>(bytes.data())), flags);
    } catch (const cv::Exception& e) {
        fail(path, std::string("not a readable image (") + e.err + ")");
    }
    if (image.empty()) fail(path, "not a readable image (corrupt, truncated or not an image format)");
    return image;
}

}  // namespace

cv::Mat read_rgb(const std::string& path) {
    const std::vector<uint8_t> bytes = read_image_file(path);
    if (is_jpeg(bytes)) return decode_jpeg_rgb(path, bytes);
    const cv::Mat image = decode(path, bytes, cv::IMREAD_UNCHANGED);
    if (image.depth() != CV_8U) fail(path, "colour image must be 8-bit per channel");
    cv::Mat rgb;
    switch (image.channels()) {
        case 3: cv::cvtColor(image, rgb, cv::COLOR_BGR2RGB); break;
        case 4: cv::cvtColor(image, rgb, cv::COLOR_BGRA2RGB); break;
        default: fail(path, "colour image has " + std::to_string(image.channels()) + " channel(s), expected 3");
    }
    return rgb;
}

cv::Mat read_depth_raw(const std::string& path) {
    const std::vector<uint8_t> bytes = read_image_file(path);
    if (is_jpeg(bytes)) fail(path, "depth cannot be a JPEG (lossy, 8-bit); expected a 16-bit PNG");
    const cv::Mat depth = decode(path, bytes, cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR);
    if (depth.channels() != 1)
        fail(path, "depth must have one channel, found " + std::to_string(depth.channels()));
    if (depth.type() != CV_16UC1 && depth.type() != CV_32FC1)
        fail(path, "depth must be 16-bit unsigned or 32-bit float, found 8-bit");
    return depth;
}

}  // namespace semnav
