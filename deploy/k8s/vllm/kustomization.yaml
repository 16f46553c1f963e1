# vLLM serving the reasoner's model (OpenAI-compatible API) on a GPU; part of the GPU variant only.
apiVersion: kustomize.config.k8s.io/v1beta1
kind: Kustomization
namespace: geonav
resources:
  - vllm.yaml
