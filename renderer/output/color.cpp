#include "output/color.h"

#include <OpenColorIO/OpenColorIO.h>

#include <cstdlib>
#include <sstream>

#include "output/ocio_builtin_config.h"
#include "util/diagnostics.h"

namespace OCIO = OCIO_NAMESPACE;

namespace inkray::output {

const char* builtinOcioConfig() { return kInkrayBuiltinOcioConfig; }

struct ColorManager::Impl {
    OCIO::ConstConfigRcPtr config;
    std::string source;
};

ColorManager::ColorManager(const std::string& configPath) : impl_(std::make_unique<Impl>()) {
    try {
        if (!configPath.empty()) {
            impl_->config = OCIO::Config::CreateFromFile(configPath.c_str());
            impl_->source = configPath;
        } else if (const char* env = std::getenv("OCIO"); env && *env) {
            impl_->config = OCIO::Config::CreateFromEnv();
            impl_->source = std::string("$OCIO=") + env;
        } else {
            std::istringstream in(kInkrayBuiltinOcioConfig);
            impl_->config = OCIO::Config::CreateFromStream(in);
            impl_->source = "built-in";
        }
        impl_->config->validate();
    } catch (const OCIO::Exception& e) {
        throw InkrayError(kExitIO, std::string("OpenColorIO config: ") + e.what());
    }
}

ColorManager::~ColorManager() = default;

std::string ColorManager::description() const { return impl_->source; }
std::string ColorManager::defaultDisplay() const { return impl_->config->getDefaultDisplay(); }
std::string ColorManager::defaultView() const {
    return impl_->config->getDefaultView(impl_->config->getDefaultDisplay());
}

void ColorManager::toDisplay(float* pixels, size_t count, int channels, const std::string& display,
                             const std::string& view) const {
    if (count == 0) return;
    try {
        std::string d = display.empty() ? defaultDisplay() : display;
        std::string v = view.empty() ? impl_->config->getDefaultView(d.c_str()) : view;
        OCIO::ConstProcessorRcPtr proc =
            impl_->config->getProcessor(OCIO::ROLE_SCENE_LINEAR, d.c_str(), v.c_str(), OCIO::TRANSFORM_DIR_FORWARD);
        OCIO::ConstCPUProcessorRcPtr cpu = proc->getDefaultCPUProcessor();
        // Packed RGB with a stride that skips the other channels.
        OCIO::PackedImageDesc desc(pixels, long(count), 1, 3, OCIO::BIT_DEPTH_F32, sizeof(float),
                                   ptrdiff_t(sizeof(float)) * channels, ptrdiff_t(sizeof(float)) * channels * long(count));
        cpu->apply(desc);
    } catch (const OCIO::Exception& e) {
        throw InkrayError(kExitIO, std::string("OpenColorIO: ") + e.what());
    }
}

}  // namespace inkray::output
