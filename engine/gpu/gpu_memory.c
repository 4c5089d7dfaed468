/* gpu_memory: buffers and images, each with its own allocation.
 *
 * Mirage holds few, large resources (one vertex and index buffer per level,
 * one texture array, per-frame uniform rings), so a dedicated allocation per
 * resource is simple and well within maxMemoryAllocationCount. */
#include <string.h>

#include "core.h"
#include "gpu.h"

static int find_memory_type(gpu_device *dev, uint32_t bits, VkMemoryPropertyFlags want,
                            VkMemoryPropertyFlags nice)
{
    int best = -1;
    for (uint32_t i = 0; i < dev->memprops.memoryTypeCount; i++) {
        VkMemoryPropertyFlags f = dev->memprops.memoryTypes[i].propertyFlags;
        if (!(bits & (1u << i)) || (f & want) != want) continue;
        if ((f & nice) == nice) return (int)i;
        if (best < 0) best = (int)i;
    }
    return best;
}

static int allocate(gpu_device *dev, VkMemoryRequirements req, gpu_mem mem, VkDeviceMemory *out,
                    bool *host_visible)
{
    VkMemoryPropertyFlags want = 0, nice = 0;
    switch (mem) {
    case GPU_MEM_DEVICE: want = 0; nice = VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT; break;
    case GPU_MEM_HOST:
        want = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
        nice = want | VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT;
        break;
    case GPU_MEM_READBACK:
        want = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;
        nice = want | VK_MEMORY_PROPERTY_HOST_CACHED_BIT;
        break;
    }
    int type = find_memory_type(dev, req.memoryTypeBits, want, nice);
    if (type < 0) {
        core_log(CORE_LOG_ERROR, "gpu", "no memory type for %llu bytes", (unsigned long long)req.size);
        return CORE_ENOMEM;
    }
    VkResult r = vkAllocateMemory(dev->device,
                                  &(VkMemoryAllocateInfo){
                                      .sType = VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO,
                                      .allocationSize = req.size,
                                      .memoryTypeIndex = (uint32_t)type,
                                  },
                                  NULL, out);
    if (r != VK_SUCCESS) {
        core_log(CORE_LOG_ERROR, "gpu", "cannot allocate %llu bytes of GPU memory (%s)",
                 (unsigned long long)req.size, gpu_result_name(r));
        return CORE_ENOMEM;
    }
    *host_visible = dev->memprops.memoryTypes[type].propertyFlags & VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT;
    return CORE_OK;
}

int gpu_buffer_create(gpu_device *dev, VkDeviceSize size, VkBufferUsageFlags usage, gpu_mem mem,
                      gpu_buffer *out)
{
    memset(out, 0, sizeof *out);
    if (size == 0) size = 16;
    if (mem == GPU_MEM_DEVICE) usage |= VK_BUFFER_USAGE_TRANSFER_DST_BIT;
    GPU_CHECK(vkCreateBuffer(dev->device,
                             &(VkBufferCreateInfo){
                                 .sType = VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO,
                                 .size = size,
                                 .usage = usage,
                                 .sharingMode = VK_SHARING_MODE_EXCLUSIVE,
                             },
                             NULL, &out->buffer));
    VkMemoryRequirements req;
    vkGetBufferMemoryRequirements(dev->device, out->buffer, &req);
    bool host = false;
    int err = allocate(dev, req, mem, &out->memory, &host);
    if (err) {
        vkDestroyBuffer(dev->device, out->buffer, NULL);
        memset(out, 0, sizeof *out);
        return err;
    }
    GPU_CHECK(vkBindBufferMemory(dev->device, out->buffer, out->memory, 0));
    out->size = size;
    if (host) GPU_CHECK(vkMapMemory(dev->device, out->memory, 0, VK_WHOLE_SIZE, 0, &out->mapped));
    return CORE_OK;
}

void gpu_buffer_destroy(gpu_device *dev, gpu_buffer *b)
{
    if (!b || !b->buffer) return;
    vkDestroyBuffer(dev->device, b->buffer, NULL);
    vkFreeMemory(dev->device, b->memory, NULL);
    memset(b, 0, sizeof *b);
}

int gpu_buffer_upload(gpu_device *dev, gpu_buffer *b, const void *data, VkDeviceSize size)
{
    CORE_ASSERT(size <= b->size);
    if (b->mapped) {
        memcpy(b->mapped, data, size);
        return CORE_OK;
    }
    gpu_buffer staging;
    int err = gpu_buffer_create(dev, size, VK_BUFFER_USAGE_TRANSFER_SRC_BIT, GPU_MEM_HOST, &staging);
    if (err) return err;
    memcpy(staging.mapped, data, size);
    VkCommandBuffer cmd = gpu_oneshot_begin(dev);
    vkCmdCopyBuffer(cmd, staging.buffer, b->buffer, 1, &(VkBufferCopy){ 0, 0, size });
    err = gpu_oneshot_end(dev, cmd);
    gpu_buffer_destroy(dev, &staging);
    return err;
}

static VkImageView make_view(gpu_device *dev, VkImage image, VkFormat format,
                             VkImageAspectFlags aspect, bool array, uint32_t layers, uint32_t levels)
{
    VkImageView v;
    GPU_CHECK(vkCreateImageView(dev->device,
                                &(VkImageViewCreateInfo){
                                    .sType = VK_STRUCTURE_TYPE_IMAGE_VIEW_CREATE_INFO,
                                    .image = image,
                                    .viewType = array ? VK_IMAGE_VIEW_TYPE_2D_ARRAY : VK_IMAGE_VIEW_TYPE_2D,
                                    .format = format,
                                    .subresourceRange = { aspect, 0, levels, 0, layers },
                                },
                                NULL, &v));
    return v;
}

int gpu_image_create(gpu_device *dev, const gpu_image_desc *d, gpu_image *out)
{
    memset(out, 0, sizeof *out);
    uint32_t layers = d->layers ? d->layers : 1, levels = d->levels ? d->levels : 1;
    VkImageFormatListCreateInfo list = {
        .sType = VK_STRUCTURE_TYPE_IMAGE_FORMAT_LIST_CREATE_INFO,
        .viewFormatCount = 2,
        .pViewFormats = (VkFormat[]){ d->format, d->alt_format },
    };
    GPU_CHECK(vkCreateImage(dev->device,
                            &(VkImageCreateInfo){
                                .sType = VK_STRUCTURE_TYPE_IMAGE_CREATE_INFO,
                                .pNext = d->alt_format ? &list : NULL,
                                .flags = d->alt_format ? VK_IMAGE_CREATE_MUTABLE_FORMAT_BIT : 0,
                                .imageType = VK_IMAGE_TYPE_2D,
                                .format = d->format,
                                .extent = { d->width, d->height, 1 },
                                .mipLevels = levels,
                                .arrayLayers = layers,
                                .samples = VK_SAMPLE_COUNT_1_BIT,
                                .tiling = VK_IMAGE_TILING_OPTIMAL,
                                .usage = d->usage,
                                .sharingMode = VK_SHARING_MODE_EXCLUSIVE,
                                .initialLayout = VK_IMAGE_LAYOUT_UNDEFINED,
                            },
                            NULL, &out->image));
    VkMemoryRequirements req;
    vkGetImageMemoryRequirements(dev->device, out->image, &req);
    bool host = false;
    int err = allocate(dev, req, GPU_MEM_DEVICE, &out->memory, &host);
    if (err) {
        vkDestroyImage(dev->device, out->image, NULL);
        memset(out, 0, sizeof *out);
        return err;
    }
    GPU_CHECK(vkBindImageMemory(dev->device, out->image, out->memory, 0));
    out->view = make_view(dev, out->image, d->format, d->aspect, d->array_view, layers, levels);
    if (d->alt_format)
        out->view_alt = make_view(dev, out->image, d->alt_format, d->aspect, d->array_view, layers, levels);
    out->format = d->format;
    out->width = d->width;
    out->height = d->height;
    out->layers = layers;
    out->levels = levels;
    return CORE_OK;
}

void gpu_image_destroy(gpu_device *dev, gpu_image *img)
{
    if (!img || !img->image) return;
    if (img->view_alt) vkDestroyImageView(dev->device, img->view_alt, NULL);
    vkDestroyImageView(dev->device, img->view, NULL);
    vkDestroyImage(dev->device, img->image, NULL);
    vkFreeMemory(dev->device, img->memory, NULL);
    memset(img, 0, sizeof *img);
}

int gpu_image_upload(gpu_device *dev, gpu_image *img, const void *texels, VkDeviceSize size)
{
    gpu_buffer staging;
    int err = gpu_buffer_create(dev, size, VK_BUFFER_USAGE_TRANSFER_SRC_BIT, GPU_MEM_HOST, &staging);
    if (err) return err;
    memcpy(staging.mapped, texels, size);
    VkCommandBuffer cmd = gpu_oneshot_begin(dev);
    gpu_image_barrier(cmd, img->image, VK_IMAGE_ASPECT_COLOR_BIT, VK_IMAGE_LAYOUT_UNDEFINED,
                      VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, VK_PIPELINE_STAGE_2_NONE, 0,
                      VK_PIPELINE_STAGE_2_COPY_BIT, VK_ACCESS_2_TRANSFER_WRITE_BIT);
    VkDeviceSize texels_all = 0;
    for (uint32_t l = 0; l < img->levels; l++)
        texels_all += (VkDeviceSize)CORE_MAX(img->width >> l, 1u) * CORE_MAX(img->height >> l, 1u) * img->layers;
    CORE_ASSERT(texels_all > 0 && size % texels_all == 0);
    VkDeviceSize texel_bytes = size / texels_all, offset = 0;
    VkBufferImageCopy regions[16];
    CORE_ASSERT(img->levels <= CORE_COUNTOF(regions));
    for (uint32_t l = 0; l < img->levels; l++) {
        uint32_t w = CORE_MAX(img->width >> l, 1u), h = CORE_MAX(img->height >> l, 1u);
        regions[l] = (VkBufferImageCopy){
            .bufferOffset = offset,
            .imageSubresource = { VK_IMAGE_ASPECT_COLOR_BIT, l, 0, img->layers },
            .imageExtent = { w, h, 1 },
        };
        offset += (VkDeviceSize)w * h * img->layers * texel_bytes;
    }
    vkCmdCopyBufferToImage(cmd, staging.buffer, img->image, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, img->levels,
                           regions);
    gpu_image_barrier(cmd, img->image, VK_IMAGE_ASPECT_COLOR_BIT, VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL,
                      VK_IMAGE_LAYOUT_SHADER_READ_ONLY_OPTIMAL, VK_PIPELINE_STAGE_2_COPY_BIT,
                      VK_ACCESS_2_TRANSFER_WRITE_BIT, VK_PIPELINE_STAGE_2_FRAGMENT_SHADER_BIT,
                      VK_ACCESS_2_SHADER_SAMPLED_READ_BIT);
    err = gpu_oneshot_end(dev, cmd);
    gpu_buffer_destroy(dev, &staging);
    return err;
}
