# Model endpoints (OpenAI-compatible chat completions). Keys come from the environment
# variable named by api_key_env; they never appear in logs or MCAP files.
# response_format: json_schema (strict schema), json_object, json_object_schema (llama.cpp:
# {"type": "json_object", "schema": ...}) or none (schema only in the prompt).
# system_role (default true): false for a model without one (Gemma): system prompts open the
# first user message.
# Prices are USD per million tokens; check your provider's current prices.
models:
  deepseek-v3:
    base_url: https://api.deepseek.com/v1
    model: deepseek-chat
    api_key_env: DEEPSEEK_API_KEY
    response_format: json_object
    max_concurrency: 16
    timeout_s: 180
    price_in_per_mtok: 0.27
    price_out_per_mtok: 1.10
  deepseek-r1-70b:
    base_url: https://api.groq.com/openai/v1
    model: deepseek-r1-distill-llama-70b
    api_key_env: GROQ_API_KEY
    response_format: json_object
    max_concurrency: 8
    rpm: 30
    timeout_s: 180
    max_tokens: 8192
    price_in_per_mtok: 0.75
    price_out_per_mtok: 0.99
  llama-4-17b:
    base_url: https://api.groq.com/openai/v1
    model: meta-llama/llama-4-scout-17b-16e-instruct
    api_key_env: GROQ_API_KEY
    response_format: json_object
    max_concurrency: 8
    rpm: 30
    price_in_per_mtok: 0.11
    price_out_per_mtok: 0.34
  gpt-4o-mini:
    base_url: https://api.openai.com/v1
    model: gpt-4o-mini
    api_key_env: OPENAI_API_KEY
    response_format: json_schema
    max_concurrency: 16
    price_in_per_mtok: 0.15
    price_out_per_mtok: 0.60
  gemma2-27b:
    base_url: https://api.together.xyz/v1
    model: google/gemma-2-27b-it
    api_key_env: TOGETHER_API_KEY
    response_format: json_object
    system_role: false
    max_concurrency: 8
    price_in_per_mtok: 0.80
    price_out_per_mtok: 0.80
  ollama-llama3:
    base_url: http://127.0.0.1:11434/v1
    model: llama3.1:8b
    response_format: json_object
    max_concurrency: 1
    timeout_s: 600
  llama-cpp-local:
    base_url: http://127.0.0.1:8080/v1
    model: local
    response_format: json_object_schema
    max_concurrency: 1
    timeout_s: 600
  local-gemma:
    base_url: http://127.0.0.1:8765/v1
    model: gemma-3-270m
    response_format: json_object_schema
    system_role: false
    max_concurrency: 1
    timeout_s: 600
    max_tokens: 512
