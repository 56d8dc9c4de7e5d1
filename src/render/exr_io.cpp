// SPDX-License-Identifier: MIT
// OpenEXR through in-memory streams.
#include "exr_io.h"

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfIO.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfOutputFile.h>

#include <cstring>
#include <exception>

namespace tritrace::detail {

namespace {

class MemoryOStream final : public Imf::OStream {
public:
    MemoryOStream()
        : Imf::OStream("<memory>") {}
    void write(const char c[], int n) override {
        if (pos_ + std::size_t(n) > data_.size())
            data_.resize(pos_ + std::size_t(n));
        std::memcpy(data_.data() + pos_, c, std::size_t(n));
        pos_ += std::size_t(n);
    }
    std::uint64_t tellp() override { return pos_; }
    void seekp(std::uint64_t pos) override { pos_ = pos; }
    std::vector<char> data_;

private:
    std::size_t pos_ = 0;
};

class MemoryIStream final : public Imf::IStream {
public:
    explicit MemoryIStream(const std::vector<unsigned char>& d)
        : Imf::IStream("<memory>")
        , d_(d) {}
    bool read(char c[], int n) override {
        if (pos_ + std::size_t(n) > d_.size())
            throw std::runtime_error("unexpected end of file");
        std::memcpy(c, d_.data() + pos_, std::size_t(n));
        pos_ += std::size_t(n);
        return pos_ < d_.size();
    }
    std::uint64_t tellg() override { return pos_; }
    void seekg(std::uint64_t pos) override { pos_ = pos; }

private:
    const std::vector<unsigned char>& d_;
    std::size_t pos_ = 0;
};

} // namespace

Expected<std::vector<char>> encode_exr(const Image& img, const std::string& path) {
    try {
        Imf::Header header(img.width, img.height);
        header.compression() = Imf::ZIP_COMPRESSION;
        for (const char* c : {"R", "G", "B"})
            header.channels().insert(c, Imf::Channel(Imf::FLOAT));
        MemoryOStream out;
        Imf::OutputFile file(out, header);
        Imf::FrameBuffer fb;
        char* base = const_cast<char*>(reinterpret_cast<const char*>(img.pixels.data()));
        const std::size_t xs = sizeof(Vec3), ys = sizeof(Vec3) * std::size_t(img.width);
        fb.insert("R", Imf::Slice(Imf::FLOAT, base, xs, ys));
        fb.insert("G", Imf::Slice(Imf::FLOAT, base + sizeof(float), xs, ys));
        fb.insert("B", Imf::Slice(Imf::FLOAT, base + 2 * sizeof(float), xs, ys));
        file.setFrameBuffer(fb);
        file.writePixels(img.height);
        return std::move(out.data_);
    } catch (const std::exception& e) {
        return Error{path, 0, 0, std::string("cannot encode EXR: ") + e.what()};
    }
}

Expected<Image> decode_exr(const std::vector<unsigned char>& bytes, const std::string& path) {
    try {
        MemoryIStream in(bytes);
        Imf::InputFile file(in);
        const auto dw = file.header().dataWindow();
        const long w = long(dw.max.x) - dw.min.x + 1, h = long(dw.max.y) - dw.min.y + 1;
        if (w <= 0 || h <= 0 || w > 65536 || h > 65536)
            return Error{path, 0, 0, "EXR image size out of range"};
        Image img(static_cast<int>(w), static_cast<int>(h));
        const bool grey =
            !file.header().channels().findChannel("R") && file.header().channels().findChannel("Y");
        Imf::FrameBuffer fb;
        char* base = reinterpret_cast<char*>(img.pixels.data()) -
                     (std::ptrdiff_t(dw.min.x) + std::ptrdiff_t(dw.min.y) * w) *
                         std::ptrdiff_t(sizeof(Vec3));
        const std::size_t xs = sizeof(Vec3), ys = sizeof(Vec3) * std::size_t(w);
        const char* names[3] = {"R", "G", "B"};
        for (int c = 0; c < (grey ? 1 : 3); ++c)
            fb.insert(grey ? "Y" : names[c],
                      Imf::Slice(Imf::FLOAT, base + c * std::ptrdiff_t(sizeof(float)), xs, ys, 1, 1,
                                 0.0));
        file.setFrameBuffer(fb);
        file.readPixels(dw.min.y, dw.max.y);
        if (grey)
            for (Vec3& p : img.pixels)
                p.y = p.z = p.x;
        return img;
    } catch (const std::exception& e) {
        return Error{path, 0, 0, std::string("cannot read EXR: ") + e.what()};
    }
}

} // namespace tritrace::detail
