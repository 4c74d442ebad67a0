#pragma once
// The OpenGL entry points hoplan uses, as a table filled through the platform's
// get-proc-address (eglGetProcAddress or OSMesaGetProcAddress). libepoxy and friends do
// not resolve OSMesa's entry points; a small explicit table works for all three paths.
#include <GL/glcorearb.h>

#include <string>

namespace hoplan::gl {

#define HOPLAN_GL_FUNCTIONS(X)                                     \
  X(PFNGLGETERRORPROC, GetError)                                  \
  X(PFNGLGETSTRINGPROC, GetString)                                \
  X(PFNGLGETSTRINGIPROC, GetStringi)                              \
  X(PFNGLGETINTEGERVPROC, GetIntegerv)                            \
  X(PFNGLGETINTEGER64VPROC, GetInteger64v)                        \
  X(PFNGLGETINTEGERI_VPROC, GetIntegeri_v)                        \
  X(PFNGLFINISHPROC, Finish)                                      \
  X(PFNGLFLUSHPROC, Flush)                                        \
  X(PFNGLCREATESHADERPROC, CreateShader)                          \
  X(PFNGLDELETESHADERPROC, DeleteShader)                          \
  X(PFNGLSHADERSOURCEPROC, ShaderSource)                          \
  X(PFNGLCOMPILESHADERPROC, CompileShader)                        \
  X(PFNGLGETSHADERIVPROC, GetShaderiv)                            \
  X(PFNGLGETSHADERINFOLOGPROC, GetShaderInfoLog)                  \
  X(PFNGLCREATEPROGRAMPROC, CreateProgram)                        \
  X(PFNGLDELETEPROGRAMPROC, DeleteProgram)                        \
  X(PFNGLATTACHSHADERPROC, AttachShader)                          \
  X(PFNGLLINKPROGRAMPROC, LinkProgram)                            \
  X(PFNGLGETPROGRAMIVPROC, GetProgramiv)                          \
  X(PFNGLGETPROGRAMINFOLOGPROC, GetProgramInfoLog)                \
  X(PFNGLUSEPROGRAMPROC, UseProgram)                              \
  X(PFNGLGETUNIFORMLOCATIONPROC, GetUniformLocation)              \
  X(PFNGLUNIFORM1IPROC, Uniform1i)                                \
  X(PFNGLUNIFORM2IPROC, Uniform2i)                                \
  X(PFNGLUNIFORM3IPROC, Uniform3i)                                \
  X(PFNGLUNIFORM4IPROC, Uniform4i)                                \
  X(PFNGLUNIFORM1FPROC, Uniform1f)                                \
  X(PFNGLUNIFORM2FPROC, Uniform2f)                                \
  X(PFNGLUNIFORM4FPROC, Uniform4f)                                \
  X(PFNGLGENBUFFERSPROC, GenBuffers)                              \
  X(PFNGLDELETEBUFFERSPROC, DeleteBuffers)                        \
  X(PFNGLBINDBUFFERPROC, BindBuffer)                              \
  X(PFNGLBINDBUFFERBASEPROC, BindBufferBase)                      \
  X(PFNGLBINDBUFFERRANGEPROC, BindBufferRange)                    \
  X(PFNGLBUFFERDATAPROC, BufferData)                              \
  X(PFNGLBUFFERSUBDATAPROC, BufferSubData)                        \
  X(PFNGLGETBUFFERSUBDATAPROC, GetBufferSubData)                  \
  X(PFNGLCLEARBUFFERSUBDATAPROC, ClearBufferSubData)              \
  X(PFNGLCOPYBUFFERSUBDATAPROC, CopyBufferSubData)                \
  X(PFNGLDISPATCHCOMPUTEPROC, DispatchCompute)                    \
  X(PFNGLMEMORYBARRIERPROC, MemoryBarrier)                        \
  X(PFNGLGENQUERIESPROC, GenQueries)                              \
  X(PFNGLDELETEQUERIESPROC, DeleteQueries)                        \
  X(PFNGLQUERYCOUNTERPROC, QueryCounter)                          \
  X(PFNGLGETQUERYIVPROC, GetQueryiv)                              \
  X(PFNGLGETQUERYOBJECTIVPROC, GetQueryObjectiv)                  \
  X(PFNGLGETQUERYOBJECTUI64VPROC, GetQueryObjectui64v)

struct Api {
#define HOPLAN_GL_MEMBER(type, name) type name = nullptr;
  HOPLAN_GL_FUNCTIONS(HOPLAN_GL_MEMBER)
#undef HOPLAN_GL_MEMBER
};

using ProcLoader = void* (*)(const char* name, void* user);

// Fills `api` through `loader`; on failure returns false and names the missing entry
// points in `missing`.
bool load_api(Api& api, ProcLoader loader, void* user, std::string& missing);

// The table of the context made current last (one GL context is current per process
// in hoplan; the runtime owns it).
Api& api();

// Throws std::runtime_error("<what>: GL error 0x...") if glGetError reports one.
void check_error(const char* what);

}  // namespace hoplan::gl
