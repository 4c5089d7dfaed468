/* gpu_frame: frames in flight, each with its fence, command buffer and the
 * resources retired while it was recorded (destroyed once its fence signals
 * again, never behind vkDeviceWaitIdle). */
#include <string.h>

#include "core.h"
#include "gpu.h"

int gpu_frames_init(gpu_device *dev, gpu_frames *f)
{
    memset(f, 0, sizeof *f);
    for (int i = 0; i < GPU_FRAMES; i++) {
        gpu_frame *fr = &f->frame[i];
        GPU_CHECK(vkCreateCommandPool(dev->device,
                                      &(VkCommandPoolCreateInfo){
                                          .sType = VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO,
                                          .flags = VK_COMMAND_POOL_CREATE_TRANSIENT_BIT,
                                          .queueFamilyIndex = dev->queue_family,
                                      },
                                      NULL, &fr->pool));
        GPU_CHECK(vkAllocateCommandBuffers(dev->device,
                                           &(VkCommandBufferAllocateInfo){
                                               .sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO,
                                               .commandPool = fr->pool,
                                               .level = VK_COMMAND_BUFFER_LEVEL_PRIMARY,
                                               .commandBufferCount = 1,
                                           },
                                           &fr->cmd));
        GPU_CHECK(vkCreateFence(dev->device,
                                &(VkFenceCreateInfo){ .sType = VK_STRUCTURE_TYPE_FENCE_CREATE_INFO,
                                                      .flags = VK_FENCE_CREATE_SIGNALED_BIT },
                                NULL, &fr->fence));
        GPU_CHECK(vkCreateSemaphore(dev->device,
                                    &(VkSemaphoreCreateInfo){ .sType = VK_STRUCTURE_TYPE_SEMAPHORE_CREATE_INFO },
                                    NULL, &fr->acquired));
    }
    return CORE_OK;
}

static void run_retired(gpu_device *dev, gpu_frame *fr)
{
    for (uint32_t i = 0; i < fr->retired_count; i++) fr->retired[i].fn(dev, fr->retired[i].object);
    fr->retired_count = 0;
}

void gpu_frames_deinit(gpu_device *dev, gpu_frames *f)
{
    for (int i = 0; i < GPU_FRAMES; i++) {
        gpu_frame *fr = &f->frame[i];
        if (!fr->fence) continue;
        vkWaitForFences(dev->device, 1, &fr->fence, VK_TRUE, UINT64_MAX);
        run_retired(dev, fr);
        core_free(fr->retired);
        vkDestroySemaphore(dev->device, fr->acquired, NULL);
        vkDestroyFence(dev->device, fr->fence, NULL);
        vkDestroyCommandPool(dev->device, fr->pool, NULL);
    }
    memset(f, 0, sizeof *f);
}

gpu_frame *gpu_frames_begin(gpu_device *dev, gpu_frames *f)
{
    gpu_frame *fr = &f->frame[f->index];
    GPU_CHECK(vkWaitForFences(dev->device, 1, &fr->fence, VK_TRUE, UINT64_MAX));
    run_retired(dev, fr);
    GPU_CHECK(vkResetCommandPool(dev->device, fr->pool, 0));
    GPU_CHECK(vkBeginCommandBuffer(fr->cmd, &(VkCommandBufferBeginInfo){
                                                .sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO,
                                                .flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT,
                                            }));
    fr->serial = ++f->serial;
    return fr;
}

void gpu_frames_retire(gpu_frames *f, gpu_destroy_fn fn, void *object)
{
    gpu_frame *fr = &f->frame[f->index];
    size_t cap = fr->retired_cap;
    fr->retired = core_grow(fr->retired, sizeof *fr->retired, fr->retired_count + 1, &cap);
    fr->retired_cap = (uint32_t)cap;
    fr->retired[fr->retired_count].fn = fn;
    fr->retired[fr->retired_count].object = object;
    fr->retired_count++;
}

int gpu_frames_submit(gpu_device *dev, gpu_frames *f, VkSemaphore wait, VkSemaphore signal)
{
    gpu_frame *fr = &f->frame[f->index];
    GPU_CHECK(vkEndCommandBuffer(fr->cmd));
    GPU_CHECK(vkResetFences(dev->device, 1, &fr->fence));
    VkSemaphoreSubmitInfo wait_info = {
        .sType = VK_STRUCTURE_TYPE_SEMAPHORE_SUBMIT_INFO,
        .semaphore = wait,
        .stageMask = VK_PIPELINE_STAGE_2_COLOR_ATTACHMENT_OUTPUT_BIT,
    };
    VkSemaphoreSubmitInfo signal_info = {
        .sType = VK_STRUCTURE_TYPE_SEMAPHORE_SUBMIT_INFO,
        .semaphore = signal,
        .stageMask = VK_PIPELINE_STAGE_2_ALL_COMMANDS_BIT,
    };
    GPU_CHECK(vkQueueSubmit2(dev->queue, 1,
                             &(VkSubmitInfo2){
                                 .sType = VK_STRUCTURE_TYPE_SUBMIT_INFO_2,
                                 .waitSemaphoreInfoCount = wait ? 1 : 0,
                                 .pWaitSemaphoreInfos = &wait_info,
                                 .commandBufferInfoCount = 1,
                                 .pCommandBufferInfos = &(VkCommandBufferSubmitInfo){
                                     .sType = VK_STRUCTURE_TYPE_COMMAND_BUFFER_SUBMIT_INFO,
                                     .commandBuffer = fr->cmd,
                                 },
                                 .signalSemaphoreInfoCount = signal ? 1 : 0,
                                 .pSignalSemaphoreInfos = &signal_info,
                             },
                             fr->fence));
    return CORE_OK;
}

void gpu_frames_advance(gpu_frames *f) { f->index = (f->index + 1) % GPU_FRAMES; }
